//! The design results an analyst can trust (issue 9): over Ulm–Oberstdorf and every
//! heidelberg track, with the default optimiser settings, the answers that a rolling-stock
//! engineer would check first. Real sample data is read at run time (the heidelberg tracks
//! are built from it here); without it that part is skipped and says so.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{bools, f64s, out_dir, root, strs, torpa};

fn scan(out: &Path, table: &str) -> DataFrame {
    let dir = out.join(table);
    let mut frames = Vec::new();
    for region in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        for track in std::fs::read_dir(region.unwrap().path()).unwrap() {
            let track = track.unwrap().path();
            let mut df =
                ParquetReader::new(std::fs::File::open(track.join("part-0.parquet")).unwrap()).finish().unwrap();
            // The hive key lives in the path, not in the file.
            let id = track.file_name().unwrap().to_string_lossy().trim_start_matches("track=").to_string();
            df.with_column(Column::new("track".into(), vec![id; df.height()])).unwrap();
            frames.push(df);
        }
    }
    let mut all = frames.remove(0);
    for f in frames {
        all.vstack_mut(&f).unwrap();
    }
    all
}

/// Share of the track's length under a wire or third rail.
fn electrified_share(track: &ddm::track::Track) -> f64 {
    let subs = track.sections.iter().flat_map(|s| &s.subsections);
    let (wired, all) = subs.fold((0.0, 0.0), |(w, a), s| {
        (w + if s.supply_type != ddm::track::SupplyType::None { s.length_m } else { 0.0 }, a + s.length_m)
    });
    wired / all
}

/// Metrics that a design either has as real numbers or, where its run failed, not at all.
const METRICS: [&str; 7] = [
    "objective_lcc_eur_per_km",
    "objective_co2_wtw_kg_per_km",
    "objective_mass_t",
    "lcc_eur_per_km",
    "co2_wtw_kg_per_km",
    "energy_kwh_per_km",
    "mass_t",
];

/// (a), (b) and (d) of the sanity matrix on one results folder; returns the cheapest
/// feasible architecture per track.
fn check(out: &Path, tracks: &[PathBuf]) -> Vec<(String, String)> {
    let designs = scan(out, "designs");
    let track = strs(&designs, "track");
    let arch = strs(&designs, "architecture");
    let feasible = bools(&designs, "feasible");
    let zero_emission = bools(&designs, "zero_emission");
    let lcc = f64s(&designs, "lcc_eur_per_km");
    let (start, end, refill, usable) = (
        f64s(&designs, "storage_start_kwh"),
        f64s(&designs, "storage_end_kwh"),
        f64s(&designs, "storage_refill_kwh"),
        f64s(&designs, "storage_usable_kwh"),
    );
    let metrics: Vec<Vec<Option<f64>>> = METRICS.iter().map(|m| f64s(&designs, m)).collect();
    let parts: Vec<Vec<Option<f64>>> = ["capital", "replacement", "energy", "maintenance"]
        .iter()
        .map(|p| f64s(&designs, &format!("lcc_{p}_eur_per_km")))
        .collect();
    for i in 0..designs.height() {
        // (d) a feasible design has every metric, finite; an infeasible one no fake 0.0.
        for (m, values) in METRICS.iter().zip(&metrics) {
            match values[i] {
                Some(v) if feasible[i] => assert!(v.is_finite(), "{} {}: {m} = {v}", track[i], arch[i]),
                None if feasible[i] => panic!("{} {}: a feasible design without {m}", track[i], arch[i]),
                Some(v) => assert!(v != 0.0 && v.is_finite(), "{} {} (infeasible): {m} = {v}", track[i], arch[i]),
                None => {}
            }
        }
        // A row's LCC is the sum of its parts written in the same row.
        if let Some(total) = lcc[i] {
            let sum: f64 = parts.iter().map(|p| p[i].unwrap()).sum();
            assert!((sum - total).abs() <= 1e-9 * total, "{} {}: parts {sum} ≠ {total}", track[i], arch[i]);
        }
        // (b) no feasible design uses storage energy that nobody pays for.
        if feasible[i] {
            let (s, e, r, u) = (start[i].unwrap(), end[i].unwrap(), refill[i].unwrap(), usable[i].unwrap());
            assert!(s - e - r <= 0.01 * u + 1e-9, "{} {}: {s} − {e} − {r} kWh of {u}", track[i], arch[i]);
        }
    }
    let mut cheapest = Vec::new();
    for file in tracks {
        let t = ddm::read_track(file).unwrap();
        let best = (0..designs.height())
            .filter(|&i| track[i] == t.id && feasible[i])
            .min_by(|&a, &b| lcc[a].unwrap().total_cmp(&lcc[b].unwrap()))
            .unwrap_or_else(|| panic!("{}: no feasible design", t.id));
        let share = electrified_share(&t);
        println!(
            "{:<48} electrified {:>5.1} %  cheapest {:<26} {:.3} €/km",
            t.id,
            share * 100.0,
            arch[best],
            lcc[best].unwrap()
        );
        // (a) under the wire, nothing that needs a diesel engine is cheapest.
        if share >= 0.95 {
            assert!(zero_emission[best], "{}: {:.0} % electrified, cheapest is {}", t.id, share * 100.0, arch[best]);
        }
        cheapest.push((t.id.clone(), arch[best].clone()));
    }
    cheapest
}

fn best_lcc(out: &Path) -> Vec<(String, Option<f64>)> {
    let best = scan(out, "best");
    strs(&best, "architecture").into_iter().zip(f64s(&best, "lcc_eur_per_km")).collect()
}

#[test]
fn ulm_oberstdorf_default_run_is_sane_and_finds_every_architectures_best() {
    let dir = out_dir("sanity-ulm");
    let out = dir.join("default");
    let o = torpa(&["optimize", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cheapest = check(&out, &[root().join("data/tracks/ulm-oberstdorf.xml")]);
    assert_eq!(cheapest.len(), 1);
    // Each architecture's best in the default run lies within 2 % of a run whose catalogue
    // holds that architecture alone, with the same budget (100 × 100).
    let catalogue = std::fs::read_to_string(root().join("config/architectures.toml")).unwrap();
    let blocks: Vec<&str> = catalogue.split("[[architecture]]").skip(1).collect();
    let mixed = best_lcc(&out);
    assert_eq!(mixed.len(), blocks.len(), "one best row per architecture");
    for block in blocks {
        let file = dir.join("alone.toml");
        std::fs::write(&file, format!("[[architecture]]{block}")).unwrap();
        let alone_out = dir.join("alone");
        let _ = std::fs::remove_dir_all(&alone_out);
        let o = torpa(&["optimize", "--architectures", file.to_str().unwrap(), "--out", alone_out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let [(id, alone)] = &best_lcc(&alone_out)[..] else { panic!("one row") };
        let alone = *alone;
        let (_, default) = mixed.iter().find(|(a, _)| a == id).unwrap();
        println!("{id:<26} default {default:?}  alone {alone:?}");
        match (default, alone) {
            (Some(d), Some(a)) => assert!((d - a) / a <= 0.02, "{id}: {d} against {a} alone"),
            (None, None) => {} // no feasible design either way (the EMU off the wire)
            other => panic!("{id}: {other:?}"),
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn heidelberg_default_batch_is_sane() {
    let Some(data) = crate::tracks::sample_data() else { return };
    let dir = out_dir("sanity-heidelberg");
    let tracks = dir.join("heidelberg");
    let o = crate::tracks::tracks(&root().join("config/regions/heidelberg.toml"), &data, &tracks);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files = crate::tracks::xml_files(&tracks);
    assert!(files.len() >= 10, "{} heidelberg tracks", files.len());
    let out = dir.join("results");
    let o = torpa(&["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cheapest = check(&out, &files);
    // Every heidelberg line is under the wire: none is won by a diesel.
    assert_eq!(cheapest.len(), files.len());
    // The region's summary recommends, per track, the cheapest feasible design found.
    let summary = dir.join("summary");
    let o = crate::summarize(&tracks, &out, &summary);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = ParquetReader::new(std::fs::File::open(summary.join("summary.parquet")).unwrap()).finish().unwrap();
    assert_eq!(s.height(), files.len());
    let (ids, recommended) = (strs(&s, "track"), strs(&s, "best_architecture"));
    let (best, zero, premium) = (
        f64s(&s, "best_lcc_eur_per_km"),
        f64s(&s, "zero_emission_lcc_eur_per_km"),
        f64s(&s, "zero_emission_premium_eur_per_km"),
    );
    for (i, id) in ids.iter().enumerate() {
        let (_, arch) = cheapest.iter().find(|(t, _)| t == id).unwrap();
        assert_eq!(&recommended[i], arch, "{id}");
        assert!((premium[i].unwrap() - (zero[i].unwrap() - best[i].unwrap())).abs() < 1e-12);
        assert!(premium[i].unwrap() >= 0.0);
    }
    let md = std::fs::read_to_string(summary.join("summary.md")).unwrap();
    assert!(md.contains(&format!("- tracks: {}", files.len())), "{md}");
    let geo: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary.join("summary.geojson")).unwrap()).unwrap();
    assert_eq!(geo["features"].as_array().unwrap().len(), files.len());
    let map = std::fs::read_to_string(summary.join("summary.svg")).unwrap();
    assert!(map.contains("<polyline"));
    // The map draws every station of the region once (issue 20, item 8) and names the
    // recommendation as the plots do.
    let stations = ParquetReader::new(std::fs::File::open(tracks.join("stations.parquet")).unwrap()).finish().unwrap();
    assert_eq!(map.matches(r##"stroke="#222""##).count(), stations.height());
    assert!(map.contains("Electric multiple unit on the overhead line") && !map.contains(">emu<"));
    // Each track's Pareto plot, on axes common to the region: the main panel's frame and
    // ticks are the same in every plot.
    let axes = |t: &str| {
        let svg = std::fs::read_to_string(summary.join("plots/region=heidelberg").join(format!("{t}.svg"))).unwrap();
        let from = svg.find("<rect x=\"90\"").expect("the main panel");
        svg[from..from + svg[from..].find("<circle").unwrap()].to_string()
    };
    let first = axes(&ids[0]);
    for id in &ids[1..] {
        assert_eq!(axes(id), first, "{id}: other axes than {}", ids[0]);
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// Where a design's runs have no fixed point on a short line (the end state jumps across the
/// start where the engine's start-stop decision flips), the inner loop judges the design on a
/// day alternating between the two kinds of run (`alternating_share`). That day is checked
/// here against a day actually driven: 60 runs one after another, each from where the last
/// ended. Its mean fuel must agree to what the loop's own tolerance allows a converged
/// design: 1 % of the storage window refilled through the engine at its best efficiency,
/// plus 0.1 % for the fuel carried.
#[test]
fn an_alternating_day_burns_what_a_day_of_runs_burns() {
    use torpa::design::{
        catalog::{ArchitectureCatalog, ComponentCatalog},
        config::DesignConfig,
        framework::{Design, DesignSpace, N_SIZES},
    };
    let Some(data) = crate::tracks::sample_data() else { return };
    let dir = out_dir("alternating-day");
    let tracks = dir.join("heidelberg");
    let o = crate::tracks::tracks(&root().join("config/regions/heidelberg.toml"), &data, &tracks);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let config = root().join("config");
    let read = |f: &str| std::fs::read_to_string(config.join(f)).unwrap();
    let components = ComponentCatalog::parse(&read("components.toml"), &config.join("components.toml")).unwrap();
    let space = DesignSpace {
        // S5 Eppingen → Heidelberg, 11.4 km, 13 stops.
        track: ddm::read_track(&tracks.join("osm-2322480.xml")).unwrap(),
        catalog: ArchitectureCatalog::parse(&read("architectures.toml"), "architectures.toml").unwrap(),
        components: components.clone(),
        config: DesignConfig::parse(&read("design.toml"), "design.toml").unwrap(),
        network_day: false,
        envelopes: Default::default(),
    };
    let arch = space.catalog.architectures.iter().position(|a| a.id == "diesel_battery").unwrap();
    let best_efficiency = components.curves["diesel_engine"].iter().map(|p| p[1]).fold(0.0, f64::max)
        * components.values["generator_chain"]["efficiency"];
    let j_per_l = components.values["energy"]["diesel_lhv_kwh_per_l"] * 3.6e6;
    let mut alternating = 0;
    for diesel_kw in [470.0, 480.0, 500.0, 510.0, 520.0] {
        for battery_kwh in [89.0, 103.0, 106.0, 108.0] {
            let mut d = Design { architecture: arch, sizes: [None; N_SIZES] };
            (d.sizes[0], d.sizes[1]) = (Some(diesel_kw), Some(battery_kwh));
            let r = space.evaluate(&d, None);
            let e = &r.extra;
            if !e.alternating_share.is_finite() {
                continue;
            }
            alternating += 1;
            assert_eq!(e.converged, 1.0, "{diesel_kw} kW + {battery_kwh} kWh: {:?}", r.constraints);
            assert!(e.alternating_share > 0.0 && e.alternating_share < 1.0);
            let day = space.day_of_runs(&d, e, 60).unwrap();
            let driven = day.diesel_l / day.runs as f64;
            let allowed = 0.01 * e.storage_usable_kwh * 3.6e6 / best_efficiency / j_per_l + 0.001 * driven;
            println!(
                "{diesel_kw} kW + {battery_kwh} kWh: the loop's day {:.4} l a run ({:.3} of its runs rising), \
                 60 runs driven {driven:.4} l ({} rising), allowed ±{allowed:.4} l",
                e.diesel_l, e.alternating_share, day.rising
            );
            assert!((e.diesel_l - driven).abs() <= allowed, "{diesel_kw} kW + {battery_kwh} kWh");
            // Both kinds of run happen in the day driven.
            assert!(day.rising > 0 && day.rising < day.runs, "{day:?}");
        }
    }
    assert!(alternating >= 2, "only {alternating} designs of the grid alternate: the check checks nothing");
    std::fs::remove_dir_all(dir).unwrap();
}
