//! `torpa network` (issue 21): sharing pays and nothing is counted twice, each against a figure
//! worked out here from the catalogue — a shared terminus charger paid once, a wire island
//! that makes a battery line feasible and whose cost is counted, never dearer than the lines
//! alone, one type never cheaper than one per line, the same seed byte for byte.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{bools, f64s, out_dir, root, strs, torpa};

fn read(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .finish()
        .unwrap()
}

fn lists(df: &DataFrame, col: &str) -> Vec<Vec<String>> {
    let c = df.column(col).unwrap().list().unwrap();
    (0..c.len())
        .map(|i| {
            c.get_as_series(i).map_or(vec![], |s| {
                let s = s.str().unwrap().clone();
                (0..s.len()).map(|k| s.get(k).unwrap_or_default().to_string()).collect()
            })
        })
        .collect()
}

/// A value of config/components.toml.
fn component(group: &str, key: &str) -> f64 {
    let text = std::fs::read_to_string(root().join("config/components.toml")).unwrap();
    let doc: toml::Table = toml::from_str(&text).unwrap();
    doc[group][key].as_float().unwrap_or_else(|| panic!("{group}.{key}"))
}

fn crf(rate: f64, years: f64) -> f64 {
    let q = (1.0f64 + rate).powf(years);
    rate * q / (q - 1.0)
}

/// An unwired, level line through `stations` (id, lon, lat), the sections' lengths in km,
/// from the validation track's first subsection (its speed limit, no supply).
fn line(id: &str, stations: &[(&str, f64, f64)], km: &[f64]) -> String {
    let ulm = ddm::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
    let mut t = ulm.clone();
    t.id = id.into();
    t.name = format!("line {id}");
    t.stations = stations
        .iter()
        .map(|(s, lon, lat)| ddm::track::Station {
            id: (*s).into(),
            name: format!("Station {s}"),
            lon_deg: Some(*lon),
            lat_deg: Some(*lat),
            ..ulm.stations[2].clone()
        })
        .collect();
    let mut sub = ulm.sections[2].subsections[0].clone();
    sub.supply_type = ddm::track::SupplyType::None;
    (sub.power_supply_kw, sub.voltage_v, sub.frequency_hz) = (None, None, None);
    (sub.altitude_difference_m, sub.inclination_permille, sub.curve_radius_m, sub.max_speed_kmh) =
        (0.0, 0.0, None, 100.0);
    t.sections = km
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let mut s = ulm.sections[2].clone();
            s.from = stations[i].0.into();
            s.to = stations[i + 1].0.into();
            (s.reversal, s.track_time_s, s.stationary_power_supply_kw, s.destination_power_supply_kw) =
                (false, None, None, None);
            s.stationary_time_s = if i == 0 { 0.0 } else { 30.0 };
            // Subsections of at most 50 km (the format's limit is 100 km).
            let n = (k / 50.0).ceil().max(1.0);
            s.subsections =
                (0..n as usize).map(|_| ddm::track::Subsection { length_m: k * 1e3 / n, ..sub.clone() }).collect();
            s
        })
        .collect();
    ddm::track::write_track_string(&t)
}

/// config/architectures.toml with only battery_electric, its battery at most `battery_max` kWh.
fn battery_only(dir: &Path, battery_max: f64) -> PathBuf {
    let text = std::fs::read_to_string(root().join("config/architectures.toml")).unwrap();
    let parts: Vec<&str> = text.split("[[architecture]]").collect();
    let last = parts.last().unwrap();
    let tail = &last[last.find("\n[steps]").unwrap()..];
    let block = parts.iter().find(|b| b.contains("id = \"battery_electric\"")).unwrap();
    let block = block.split("\n[steps]").next().unwrap().replace(
        "{ name = \"battery_kwh\", low = 100.0, high = 1500.0 }",
        &format!("{{ name = \"battery_kwh\", low = 100.0, high = {battery_max:.1} }}"),
    );
    let path = dir.join("architectures.toml");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(&path, format!("{}[[architecture]]{block}{tail}", parts[0])).unwrap();
    path
}

fn network(tracks: &Path, out: &Path, architectures: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "network",
        "--tracks",
        tracks.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--architectures",
        architectures.to_str().unwrap(),
        "--population",
        "16",
        "--generations",
        "4",
    ];
    args.extend(extra);
    torpa(&args)
}

/// The annuity of a charger site: what sharing one saves (the points stay: both lines'
/// trains stand at the terminus at once in the default timetable).
fn site_annuity() -> f64 {
    component("stationary_charger", "site_eur")
        * (crf(component("economics", "discount_rate"), component("economics", "vehicle_life_years"))
            + component("economics", "maintenance_share_per_year"))
}

#[test]
fn two_lines_ending_at_one_station_share_its_charger_and_pay_for_it_once() {
    let dir = out_dir("network-terminus");
    let arch = battery_only(&dir.join("config"), 1500.0);
    // Two unwired 30 km lines into X; then the same with the second ending at Y, 50 km away.
    for (case, end) in [("shared", ("X", 10.0, 48.0)), ("apart", ("Y", 10.67, 48.0))] {
        let tracks = dir.join(case).join("tracks");
        std::fs::create_dir_all(&tracks).unwrap();
        let one = line("one", &[("A1", 9.6, 48.0), ("M1", 9.8, 48.0), ("X", 10.0, 48.0)], &[15.0, 15.0]);
        let two = line("two", &[("A2", 10.0, 48.27), ("M2", 10.0, 48.13), end], &[15.0, 15.0]);
        std::fs::write(tracks.join("one.xml"), one).unwrap();
        std::fs::write(tracks.join("two.xml"), two).unwrap();
        let out = dir.join(case).join("results");
        let o = network(&tracks, &out, &arch, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let designs = read(&out.join("network/designs.parquet"));
        let best = read(&out.join("network/best.parquet"));
        assert_eq!(strs(&best, "fleet_architecture"), ["battery_electric"]);
        let best_id = best.column("design").unwrap().u32().unwrap().get(0).unwrap();
        let best_lcc = f64s(&best, "lcc_eur_per_year")[0].unwrap();
        // The same vehicle with each line's chargers its own (the sum of the lines alone).
        let (ids, steps, lcc) = (
            f64s(&designs, "design").iter().map(|v| v.unwrap() as u32).collect::<Vec<_>>(),
            strs(&designs, "step"),
            f64s(&designs, "lcc_eur_per_year"),
        );
        let battery = f64s(&designs, "battery_kwh");
        let me = ids.iter().position(|&i| i == best_id).unwrap();
        let alone = (0..ids.len())
            .find(|&i| steps[i] == "alone" && battery[i] == battery[me] && strs(&designs, "fleet")[i] == "single")
            .map(|i| lcc[i].unwrap())
            .unwrap();
        let chargers = read(&out.join("network/chargers.parquet"));
        let (stations, served, points) =
            (strs(&chargers, "station"), lists(&chargers, "lines_served"), f64s(&chargers, "points"));
        println!(
            "{case}: alone {alone:.0} €/year, network {best_lcc:.0} €/year, chargers {stations:?} {served:?} {points:?}"
        );
        match case {
            "shared" => {
                // One charger at X serving both lines, with a point for each train standing
                // there (both stand there at once); their origins' chargers each their own.
                let x = stations.iter().position(|s| s == "X").expect("a charger at X");
                assert_eq!(served[x], ["one", "two"]);
                assert_eq!(points[x], Some(2.0));
                assert_eq!(stations.iter().filter(|s| *s == "X").count(), 1);
                assert!(stations.iter().zip(&served).all(|(s, l)| s == "X" || l.len() == 1));
                let saved = alone - best_lcc;
                let expected = site_annuity();
                assert!(
                    (saved - expected).abs() <= 1e-6 * alone,
                    "saved {saved:.2} €/year, one charger site's annuity is {expected:.2}"
                );
                // The line table shares the chargers out among their lines: nothing counted
                // twice, nothing left out.
                let lines = read(&out.join("network/lines.parquet"));
                let share = f64s(&lines, "infrastructure_share_eur_per_year");
                let charger_year: f64 = f64s(&chargers, "cost_eur_per_year").iter().map(|c| c.unwrap()).sum();
                assert!((share.iter().map(|s| s.unwrap()).sum::<f64>() - charger_year).abs() < 1e-6);
            }
            _ => {
                // Nothing to share: the network is the lines alone.
                assert!((best_lcc - alone).abs() <= 1e-9 * alone, "{best_lcc} against {alone}");
                assert!(served.iter().all(|s| s.len() == 1), "{stations:?} {served:?}");
            }
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_wire_island_makes_a_battery_line_feasible_and_its_cost_is_counted() {
    let dir = out_dir("network-island");
    // A 400 kWh battery (280 kWh usable) cannot run 130 km of unwired line; with the 120 km
    // section wired, 10 km are left on the battery.
    let arch = battery_only(&dir.join("config"), 400.0);
    let tracks = dir.join("tracks");
    std::fs::create_dir_all(&tracks).unwrap();
    let w =
        line("w", &[("A", 9.0, 48.0), ("B", 9.07, 48.0), ("C", 10.7, 48.0), ("D", 10.77, 48.0)], &[5.0, 120.0, 5.0]);
    std::fs::write(tracks.join("w.xml"), w).unwrap();
    let out = dir.join("results");
    let o = network(&tracks, &out, &arch, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Alone, without an island, the line's battery design fails.
    let own = read(&out.join("best/region=tracks/track=w/part-0.parquet"));
    assert_eq!(bools(&own, "feasible"), [false], "the line's own best should be infeasible without wire");
    let best = read(&out.join("network/best.parquet"));
    assert_eq!(bools(&best, "feasible"), [true]);
    let islands = read(&out.join("network/islands.parquet"));
    assert_eq!(strs(&islands, "section"), ["B–C"]);
    let km = f64s(&islands, "km")[0].unwrap();
    assert!((km - 120.0).abs() < 1e-9, "{km}");
    let capital = 120.0 * component("overhead_line_island", "cost_eur_per_km")
        + component("overhead_line_island", "substation_eur");
    let per_year = capital
        * (crf(component("economics", "discount_rate"), component("overhead_line_island", "life_years"))
            + component("overhead_line_island", "maintenance_share_per_year"));
    assert!((f64s(&islands, "capital_eur")[0].unwrap() - capital).abs() < 1e-3);
    assert!((f64s(&islands, "cost_eur_per_year")[0].unwrap() - per_year).abs() < 1e-6);
    // The network's cost is the line's own plus the island's.
    let lines = read(&out.join("network/lines.parquet"));
    let own_cost = f64s(&lines, "vehicle_lcc_eur_per_year")[0].unwrap();
    let total = f64s(&best, "lcc_eur_per_year")[0].unwrap();
    assert!((total - own_cost - per_year).abs() <= 1e-9 * total, "{total} = {own_cost} + {per_year}?");
    assert!((f64s(&best, "infrastructure_eur_per_year")[0].unwrap() - per_year).abs() < 1e-6);
    std::fs::remove_dir_all(dir).unwrap();
}

/// The network against the lines alone on a sample region: per line never dearer than the
/// sum of batch's best (0.5 %), one fleet type never cheaper than one per line, and a rerun
/// with the same seed byte for byte.
fn region_against_batch(region: &str, data: &Path) {
    let dir = out_dir(&format!("network-{region}"));
    let tracks = dir.join(region);
    let o = crate::tracks::tracks(&root().join(format!("config/regions/{region}.toml")), data, &tracks);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("results");
    let args = |out: &Path, fleet: &str| {
        torpa(&[
            "network",
            "--tracks",
            tracks.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--population",
            "40",
            "--generations",
            "5",
            "--fleet",
            fleet,
        ])
    };
    let o = args(&out, "per-line");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Batch's best per line, summed.
    let mut alone = 0.0;
    for t in crate::tracks::xml_files(&tracks) {
        let id = ddm::read_track(&t).unwrap().id;
        let b = read(&out.join(format!("best/region={region}/track={id}/part-0.parquet")));
        let feasible = bools(&b, "feasible");
        alone += f64s(&b, "lcc_eur_per_year")
            .iter()
            .zip(&feasible)
            .filter(|(_, f)| **f)
            .filter_map(|(v, _)| *v)
            .fold(f64::INFINITY, f64::min);
    }
    let designs = read(&out.join("network/designs.parquet"));
    let (fleet, feasible, lcc) =
        (strs(&designs, "fleet"), bools(&designs, "feasible"), f64s(&designs, "lcc_eur_per_year"));
    let cheapest = |which: &str| {
        (0..fleet.len())
            .filter(|&i| fleet[i] == which && feasible[i])
            .map(|i| lcc[i].unwrap())
            .fold(f64::INFINITY, f64::min)
    };
    let (per_line, single) = (cheapest("per-line"), cheapest("single"));
    println!("{region}: batch's best summed {alone:.0} €/year, network per line {per_line:.0}, one type {single:.0}");
    assert!(
        per_line <= alone * 1.005,
        "{region}: the network per line {per_line:.0} is dearer than its lines alone {alone:.0}"
    );
    assert!(single >= per_line - 1e-6, "{region}: one type {single:.0} cheaper than one per line {per_line:.0}");
    // The same seed: byte-identical tables, map and summary (the lines' results copied, so
    // that the rerun starts from the same best/).
    let again = dir.join("again");
    let o = std::process::Command::new("cp").arg("-r").arg(&out).arg(&again).status().unwrap();
    assert!(o.success());
    std::fs::remove_dir_all(again.join("network")).unwrap();
    let o = args(&again, "per-line");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "designs.parquet",
        "front.parquet",
        "best.parquet",
        "lines.parquet",
        "chargers.parquet",
        "islands.parquet",
        "map.svg",
        "summary.md",
    ] {
        assert_eq!(
            std::fs::read(out.join("network").join(f)).unwrap(),
            std::fs::read(again.join("network").join(f)).unwrap(),
            "{region}: network/{f} differs between two runs with one seed"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_network_is_never_dearer_than_its_lines_alone_and_one_type_never_cheaper_than_one_per_line() {
    let Some(data) = crate::tracks::sample_data() else { return };
    for region in ["heidelberg", "lauf"] {
        region_against_batch(region, &data);
    }
}
