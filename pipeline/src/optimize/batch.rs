//! The batch machinery: a folder of tracks surveyed (ids unique, costs estimated), dealt to
//! shards by cost, optimised at most four tracks per rayon thread in flight, each failure
//! isolated into its error row; the tally says what was done.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use rayon::prelude::*;

use super::track::{Busy, Inputs, Outcome, Show, optimize_track, write_error};

/// What a batch did: tracks optimised, skipped (unchanged inputs), failed (an error row),
/// left to another run writing them (busy), and the failures of the machine among the failed
/// (a read or write: a full disk, a lost mount), for the exit code.
pub struct Tally {
    pub shards: usize,
    pub done: usize,
    pub skipped: usize,
    pub failed: usize,
    pub busy: usize,
    pub io_failed: Vec<String>,
}

/// The track files of a folder (`*.xml`), in name order.
pub fn track_files(tracks: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(tracks)
        .with_context(|| format!("reading {}", tracks.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    Ok(files)
}

/// Optimise the tracks of `tracks` (this shard's: `--shard i/n`, or the engine's index with
/// `--shards n`) into `out` under `region`.
pub fn run(
    tracks: &Path,
    out: &Path,
    region: &str,
    inputs: &Inputs,
    shard_arg: Option<&str>,
    shards_arg: Option<usize>,
) -> anyhow::Result<Tally> {
    let files = track_files(tracks)?;
    let (shard, shards) = shard_of(shard_arg, shards_arg)?;
    let surveyed = survey(&files);
    refuse_duplicate_ids(&files, &surveyed)?;
    let mine = shard_files(&files, &surveyed, shard, shards);
    tracing::info!(region = %region, tracks = mine.len(), shard, shards, "batch");
    let started = Instant::now();
    let bar = crate::logging::progress_bar(mine.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} tracks, {elapsed} (eta {eta}) {msg}")
            .expect("valid template"),
    );
    // At most four tracks per rayon thread in flight, each pulled by a plain thread and run in
    // the rayon pool (architectures, then designs, in parallel). Tracks as rayon tasks let a
    // thread waiting inside one track steal whole other tracks: a shard then held its
    // tracks' designs all at once (4.4 GB for 305 tracks). Measured on 40 tracks: unbounded
    // 65 s / 765 MB, one at a time 74 s / 89 MB, four per thread 65 s / 235 MB. Each track is
    // logged when it finishes, not when the shard does.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<anyhow::Result<Outcome>>>> =
        mine.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..(4 * rayon::current_num_threads()).min(mine.len()).max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(p) = mine.get(i) else { break };
                    let r = (|| {
                        let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
                        // runs/ records the file as found in --tracks, so that shards and
                        // runs from other folders write the same tables.
                        let source = p.strip_prefix(tracks).unwrap_or(p).display().to_string();
                        optimize_track(&p.display().to_string(), &source, &bytes, region, inputs, out, true, Show::Log)
                    })();
                    bar.suspend(|| match &r {
                        Ok(o) if o.skipped => tracing::info!(track = %o.track_id, "unchanged inputs, skipped"),
                        Ok(o) => tracing::info!(
                            track = %o.track_id,
                            designs = o.designs,
                            pareto = o.pareto,
                            seconds = format!("{:.1}", o.seconds),
                            "optimised"
                        ),
                        Err(e) => tracing::warn!(track = %p.display(), "failed: {e:#}"),
                    });
                    bar.inc(1);
                    *slots[i].lock().expect("a track's slot") = Some(r);
                }
            });
        }
    });
    let results: Vec<(PathBuf, anyhow::Result<Outcome>)> = mine
        .iter()
        .zip(slots)
        .map(|(p, slot)| (p.clone(), slot.into_inner().expect("a track's slot").expect("every track ran")))
        .collect();
    bar.finish_and_clear();
    let (mut done, mut skipped, mut failed, mut busy) = (0, 0, 0, 0);
    // Failures of the machine (a write or read that failed: a full disk, a lost mount), not of
    // the track's data: the exit code says so, for a retry once the cause is fixed.
    let mut io_failed: Vec<String> = Vec::new();
    let ids: BTreeMap<&Path, &str> =
        files.iter().zip(&surveyed).filter_map(|(p, s)| s.id.as_deref().map(|id| (p.as_path(), id))).collect();
    for (p, r) in results {
        // An error row is keyed by the track's id where the file reads (so that fixing the
        // track removes it), else by the file's stem.
        let stem = ids
            .get(p.as_path())
            .map(|id| id.to_string())
            .unwrap_or_else(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
        match r {
            Ok(o) if o.skipped => skipped += 1,
            Ok(_) => done += 1,
            // The other run writes this track's tables and error row: none from this run.
            Err(e) if e.downcast_ref::<Busy>().is_some() => busy += 1,
            Err(e) => {
                failed += 1;
                if let Some(io) = e.chain().find_map(|c| c.downcast_ref::<std::io::Error>()) {
                    io_failed.push(format!("{stem}: {io}"));
                }
                // A full disk fails the error row too: said in the log, and the exit code
                // still says that tracks failed.
                if let Err(w) = write_error(out, region, &stem, &p, &format!("{e:#}")) {
                    tracing::error!(track = %stem, "its error row could not be written either: {w:#}");
                }
            }
        }
    }
    tracing::info!(
        region = %region,
        shard,
        shards,
        optimised = done,
        skipped,
        failed,
        busy,
        seconds = format!("{:.1}", started.elapsed().as_secs_f64()),
        "batch done"
    );
    Ok(Tally { shards, done, skipped, failed, busy, io_failed })
}

/// What the batch knows of a track file before optimising it: its id (`None` when it does not
/// read: that track fails later, recorded in `errors/`) and its estimated cost.
struct Surveyed {
    id: Option<String>,
    cost: f64,
}

/// Each file read once, in parallel: id and estimated cost (length × stops; the file size
/// for a file that does not read).
fn survey(files: &[PathBuf]) -> Vec<Surveyed> {
    files
        .par_iter()
        .map(|path| match ddm::read_track(path) {
            Ok(t) => Surveyed { cost: t.length_m() * (t.sections.len() as f64 + 1.0), id: Some(t.id) },
            Err(_) => Surveyed { id: None, cost: std::fs::metadata(path).map(|m| m.len() as f64).unwrap_or(0.0) },
        })
        .collect()
}

/// Two files with one track id would write the same results folders: refused before any work,
/// naming both files.
fn refuse_duplicate_ids(files: &[PathBuf], surveyed: &[Surveyed]) -> anyhow::Result<()> {
    let mut seen: BTreeMap<&str, &Path> = BTreeMap::new();
    for (path, s) in files.iter().zip(surveyed) {
        if let Some(id) = &s.id
            && let Some(first) = seen.insert(id, path)
        {
            bail!(
                "track id {id:?} is in two files, {} and {}: each track needs its own id (it names the results' folders)",
                first.display(),
                path.display()
            );
        }
    }
    Ok(())
}

/// The files of shard `shard` of `shards`, in file order (see [`assign_shards`]).
fn shard_files(files: &[PathBuf], surveyed: &[Surveyed], shard: usize, shards: usize) -> Vec<PathBuf> {
    if shards <= 1 {
        return files.to_vec();
    }
    let costs: Vec<f64> = surveyed.iter().map(|s| s.cost).collect();
    let to = assign_shards(&costs, shards);
    files.iter().zip(to).filter(|(_, s)| *s == shard).map(|(p, _)| p.clone()).collect()
}

/// The shard of each item: longest first, each to the least loaded shard (ties: the lower
/// shard, the earlier item) — Graham's LPT rule, within 4/3 of the best makespan, and the same
/// in every process.
pub fn assign_shards(costs: &[f64], shards: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0.0f64; shards.max(1)];
    let mut to = vec![0; costs.len()];
    for i in order {
        let target = (0..load.len()).min_by(|&a, &b| load[a].total_cmp(&load[b]).then(a.cmp(&b))).unwrap_or(0);
        load[target] += costs[i];
        to[i] = target;
    }
    to
}

#[cfg(test)]
mod tests {
    use super::assign_shards;

    #[test]
    fn shards_are_balanced_by_cost_longest_first() {
        // By hand: 7 → 0, 6 → 1, 5 → 2, 4 → 2 (least loaded, 5), 3 → 1 (6), 2 → 0 (7): 9 each.
        assert_eq!(assign_shards(&[7.0, 6.0, 5.0, 4.0, 3.0, 2.0], 3), [0, 1, 2, 2, 1, 0]);
        // A 130 km line gets a shard to itself; index modulo n would have given shard 0 the
        // long line and two short ones.
        assert_eq!(assign_shards(&[130.0, 2.6, 2.6, 2.6, 2.6], 2), [0, 1, 1, 1, 1]);
        // Ties go to the lower shard and the earlier item; one shard takes everything.
        assert_eq!(assign_shards(&[1.0, 1.0, 1.0], 2), [0, 1, 0]);
        assert_eq!(assign_shards(&[1.0, 2.0], 1), [0, 0]);
    }
}

/// `i/n`, or the index from JOB_COMPLETION_INDEX (Kubernetes) or SLURM_ARRAY_TASK_ID with `--shards n`.
pub fn shard_of(arg: Option<&str>, shards: Option<usize>) -> anyhow::Result<(usize, usize)> {
    if let Some(a) = arg {
        let (i, n) = a.split_once('/').with_context(|| format!("--shard {a:?}: expected i/n"))?;
        let (i, n): (usize, usize) = (
            i.trim().parse().with_context(|| format!("--shard {a:?}: i is not a number"))?,
            n.trim().parse().with_context(|| format!("--shard {a:?}: n is not a number"))?,
        );
        if n == 0 || i >= n {
            bail!("--shard {a:?}: expected 0 ≤ i < n");
        }
        return Ok((i, n));
    }
    for var in ["JOB_COMPLETION_INDEX", "SLURM_ARRAY_TASK_ID"] {
        if let Ok(v) = std::env::var(var) {
            let n = shards.with_context(|| format!("{var} is set: give the number of shards with --shards"))?;
            let i: usize = v.trim().parse().with_context(|| format!("{var} = {v:?}: expected a number"))?;
            if n == 0 || i >= n {
                bail!("{var} = {i} with --shards {n}: expected 0 ≤ index < shards");
            }
            return Ok((i, n));
        }
    }
    Ok((0, 1))
}
