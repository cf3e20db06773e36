//! One Parquet encoder for every table torpa writes, so that every reader analysts use opens
//! them: polars, pyarrow (and pandas through it) and DuckDB.
//!
//! polars stores an Arrow schema in the file at its newest compatibility level, which names
//! strings `string_view`; pyarrow then refuses to merge such a column with a hive key it
//! derives as `string` ("incompatible types: string_view vs string"), so no results folder
//! opened in pyarrow or pandas. Here the stored Arrow schema is the oldest level's (plain
//! `large_string`, dictionaries of them for enums), and each file says which torpa table
//! schema it follows (`torpa:schema`), so that a folder of an older schema is recognised.

use polars::prelude::{CompatLevel, DataFrame, KeyValueMetadata, ParquetCompression, ParquetWriter, SchemaExt};

/// The version of torpa's table layouts; raised whenever a table's columns change meaning.
pub const SCHEMA_VERSION: &str = "6";

/// The Parquet bytes of `df`, tagged with the table's name and [`SCHEMA_VERSION`]; zstd at
/// its default level (3).
pub fn encode(df: &mut DataFrame, table: &str) -> anyhow::Result<Vec<u8>> {
    encode_with(df, table, ParquetCompression::Zstd(None))
}

/// [`encode`] with zstd at level 1: for a run's time series, written at every `simulate`,
/// where level 3's extra 2.5 % smaller file cost ≈ 1 ms of the command's ≈ 25.
pub fn encode_fast(df: &mut DataFrame, table: &str) -> anyhow::Result<Vec<u8>> {
    let level = polars_parquet::arrow::write::ZstdLevel::try_new(1).map_err(|e| anyhow::anyhow!("zstd level: {e}"))?;
    encode_with(df, table, ParquetCompression::Zstd(Some(level)))
}

fn encode_with(df: &mut DataFrame, table: &str, compression: ParquetCompression) -> anyhow::Result<Vec<u8>> {
    let arrow = df.schema().to_arrow(CompatLevel::oldest());
    let schema = polars_parquet::arrow::write::schema_to_metadata_key(&arrow);
    let metadata = KeyValueMetadata::from_static(vec![
        (schema.key, schema.value.unwrap_or_default()),
        ("torpa:table".into(), table.into()),
        ("torpa:schema".into(), SCHEMA_VERSION.into()),
    ]);
    let mut bytes = Vec::new();
    // A table of at most polars' default row-group size is one row group either way; saying
    // so spares the writer its path for many small chunks, whose first use fills an 8 MiB
    // buffer of zeros (a third of a `torpa simulate`'s Parquet time). Same bytes.
    const ROW_GROUP: usize = 512 * 512;
    let row_group = (1..=ROW_GROUP).contains(&df.height()).then_some(df.height());
    ParquetWriter::new(&mut bytes)
        .with_compression(compression)
        .with_row_group_size(row_group)
        .with_key_value_metadata(Some(metadata))
        .finish(df)
        .map_err(|e| anyhow::anyhow!("encoding the {table} table: {e}"))?;
    Ok(bytes)
}

/// A column of an enumeration: a polars `Enum` over `categories` in their order (the same in
/// every file, so that partitions concatenate), read as a dictionary by pyarrow, a
/// `category` by pandas and a string by DuckDB.
pub fn enum_column(name: &str, values: Vec<&str>, categories: &[&str]) -> anyhow::Result<polars::prelude::Column> {
    optional_enum_column(name, values.into_iter().map(Some).collect(), categories)
}

/// An enumeration column with nulls where a row has no value.
pub fn optional_enum_column(
    name: &str,
    values: Vec<Option<&str>>,
    categories: &[&str],
) -> anyhow::Result<polars::prelude::Column> {
    use polars::prelude::{Column, DataType, FrozenCategories};
    let dtype = DataType::from_frozen_categories(
        FrozenCategories::new(categories.iter().copied()).map_err(|e| anyhow::anyhow!("{name} categories: {e}"))?,
    );
    Column::new(name.into(), values)
        .cast(&dtype)
        .map_err(|e| anyhow::anyhow!("{name}: {e} (categories {categories:?})"))
}

/// A list column of strings, one list a row.
pub fn string_lists(name: &str, rows: &[Vec<String>]) -> polars::prelude::Column {
    use polars::prelude::{Column, NamedFrom, Series};
    let lists: Vec<Series> = rows.iter().map(|r| Series::new("".into(), r.as_slice())).collect();
    Column::new(name.into(), lists)
}

/// The torpa schema version a Parquet file says it follows (`torpa:schema`), if any: files
/// written before version 2 carry none.
fn schema_version(
    r: &mut polars::prelude::ParquetReader<std::fs::File>,
) -> polars::prelude::PolarsResult<Option<String>> {
    Ok(r.get_metadata()?
        .key_value_metadata()
        .as_ref()
        .and_then(|kv| kv.iter().find(|k| k.key == "torpa:schema"))
        .and_then(|k| k.value.clone()))
}

/// A table of torpa's, read once: an error unless it follows this build's table schema,
/// naming both versions and what to do.
pub fn read_checked(path: &std::path::Path) -> anyhow::Result<DataFrame> {
    use polars::prelude::{ParquetReader, SerReader};
    let f = std::fs::File::open(path).map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
    let mut r = ParquetReader::new(f);
    let version = schema_version(&mut r).map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
    match version {
        Some(v) if v == SCHEMA_VERSION => r.finish().map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display())),
        found => anyhow::bail!(
            "{}: written under torpa table schema {}, this build reads schema {SCHEMA_VERSION}: rerun torpa batch into this folder (it rebuilds tracks of an older schema) or into a new one",
            path.display(),
            found.map_or("1 (before schema versions)".to_string(), |v| v)
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use polars::prelude::{Column, ParquetWriter};

    #[test]
    fn a_file_of_an_older_schema_is_named_as_such() {
        let dir = std::env::temp_dir().join(format!("torpa-schema-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut df = DataFrame::new(1, vec![Column::new("x".into(), [1.0])]).unwrap();
        let ours = dir.join("ours.parquet");
        std::fs::write(&ours, encode(&mut df, "test").unwrap()).unwrap();
        assert_eq!(read_checked(&ours).unwrap(), df);
        // As written before schema versions: polars' plain writer.
        let old = dir.join("old.parquet");
        let mut bytes = Vec::new();
        ParquetWriter::new(&mut bytes).finish(&mut df).unwrap();
        std::fs::write(&old, bytes).unwrap();
        let e = read_checked(&old).unwrap_err().to_string();
        assert!(
            e.contains("schema 1 (before schema versions)") && e.contains(&format!("reads schema {SCHEMA_VERSION}")),
            "{e}"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// The README states the schema the files carry (issue 20, item 6: it said 2 of files
    /// that said 3).
    #[test]
    fn the_readme_states_the_schema_version() {
        let readme = include_str!("../../../README.md");
        assert!(
            readme.contains(&format!("`torpa:schema`, now {SCHEMA_VERSION})")),
            "README.md: torpa:schema is {SCHEMA_VERSION}"
        );
    }
}
