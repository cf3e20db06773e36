//! The results folder's hive-partitioned tables: where a table's partition lies
//! (`<out>/<table>/region=R/track=T/part-0.parquet`), region names that are path-safe, and
//! writing partitions through the folder's temporaries (`.torpa-tmp/`), never half-written.
//! Invariant: the hive keys (`region`, `track`) live in the path, not in the file — a reader
//! derives them from the path, and pyarrow refuses a column that is also a key when their
//! types differ.

use std::path::{Path, PathBuf};

use anyhow::Context;
use polars::prelude::{DataFrame, ParquetReader, SerReader};

/// A region's name as it names the results' folders (`region=R`): path-safe as a track id is,
/// so that `x/../../esc`, `a/b`, `..` or an empty name neither leave `--out` nor make an
/// invalid hive path.
pub fn region_name(name: &str) -> Result<String, String> {
    if ddm::track::is_path_safe_id(name) {
        Ok(name.to_string())
    } else {
        Err(format!(
            "region {name:?} is not a path-safe name: expected 1–128 letters, digits, '.', '_' or '-', beginning with a letter or digit"
        ))
    }
}

/// `<out>/<table>/region=R/track=T/part-0.parquet`.
pub fn partition(out: &Path, table: &str, region: &str, track: &str) -> PathBuf {
    out.join(table).join(format!("region={region}")).join(format!("track={track}")).join("part-0.parquet")
}

/// The input fingerprint a track's `runs/` row was written under, if it reads.
pub fn previous_hash(runs: &Path) -> Option<String> {
    let f = std::fs::File::open(runs).ok()?;
    let df = ParquetReader::new(f).finish().ok()?;
    df.column("input_hash").ok()?.str().ok()?.get(0).map(str::to_string)
}

/// Where a results folder's tables are written before they are renamed into place: beside
/// the tables, where no reader of `designs/`, `pareto/`, … looks.
pub const TMP_DIR: &str = ".torpa-tmp";

/// `path` is `<out>/<table>/region=R/track=T/part-0.parquet`.
pub fn encode_table(path: &Path, mut df: DataFrame) -> anyhow::Result<Vec<u8>> {
    for key in ["region", "track"] {
        let _ = df.drop_in_place(key);
    }
    let table = path.iter().rev().nth(3).map(|t| t.to_string_lossy().into_owned()).unwrap_or_default();
    crate::output::parquet::encode(&mut df, &table).with_context(|| format!("{}", path.display()))
}

pub fn stage_table(staged: &mut ddm::atomic::Staged, path: &Path, df: DataFrame) -> anyhow::Result<()> {
    let bytes = encode_table(path, df)?;
    staged.add(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

/// One table alone (an error row): its folders are made only once it is written.
pub fn write_table(path: &Path, df: DataFrame) -> anyhow::Result<()> {
    let out = path.ancestors().nth(4).unwrap_or(Path::new("."));
    let mut staged = ddm::atomic::Staged::new(&out.join(TMP_DIR));
    stage_table(&mut staged, path, df)?;
    staged.commit().with_context(|| format!("writing {}", path.display()))
}

/// Remove what killed runs left in `out`'s temporary folder (their writers are gone).
pub fn clean_leftovers(out: &Path) {
    let n = ddm::atomic::clean_stale(&out.join(TMP_DIR));
    if n > 0 {
        tracing::info!(out = %out.display(), files = n, "removed temporary files a killed run left");
    }
}
