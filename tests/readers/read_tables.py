"""Every table torpa writes, read by every reader analysts use: polars, pyarrow (hive dataset),
pandas and DuckDB. Called by tests/e2e/readers.rs with a JSON list of tables:
[{"name": …, "path": file or hive folder, "hive": bool, "bool": [cols], "int": [cols]}, …]
and CSV files to compare with their Parquet twin: {"csv": path, "parquet": path}.
Prints one line per check and "N passed, N failed"; exits 1 when any failed."""

import json
import sys

import duckdb
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.dataset as ds

passed, failed = 0, 0


def check(what, ok, detail=""):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print(f"FAILED {what}: {detail}")


def read_all(t):
    path, hive = t["path"], t["hive"]
    glob = f"{path}/**/*.parquet" if hive else path
    out = {}
    out["polars"] = pl.scan_parquet(path + ("/" if hive else ""), hive_partitioning=hive).collect()
    out["pyarrow"] = ds.dataset(path, format="parquet", partitioning="hive" if hive else None).to_table()
    out["pandas"] = pd.read_parquet(path)
    out["duckdb"] = duckdb.sql(f"select * from read_parquet('{glob}', hive_partitioning={str(hive).lower()})").pl()
    return out


def main():
    spec = json.loads(sys.argv[1])
    for t in spec["tables"]:
        name = t["name"]
        try:
            frames = read_all(t)
        except Exception as e:  # noqa: BLE001 — a reader that cannot open the table is the failure
            check(f"{name}: every reader opens it", False, repr(e))
            continue
        check(f"{name}: every reader opens it", True)
        rows = {k: (v.num_rows if isinstance(v, pa.Table) else len(v)) for k, v in frames.items()}
        check(f"{name}: the same rows everywhere", len(set(rows.values())) == 1 and min(rows.values()) > 0, rows)
        cols = {k: set(v.column_names if isinstance(v, pa.Table) else v.columns) for k, v in frames.items()}
        check(f"{name}: the same columns everywhere", len({frozenset(c) for c in cols.values()}) == 1, cols)
        schema = frames["pyarrow"].schema
        views = [f.name for f in schema if pa.types.is_string_view(f.type) or pa.types.is_binary_view(f.type)]
        check(f"{name}: plain string types", not views, views)
        if t["hive"]:
            check(f"{name}: hive keys as columns", {"region", "track"} <= cols["pyarrow"], cols["pyarrow"])
        for c in t.get("bool", []):
            check(f"{name}.{c}: bool", frames["polars"].schema[c] == pl.Boolean and pd.api.types.is_bool_dtype(frames["pandas"][c]), frames["polars"].schema.get(c))
        for c in t.get("int", []):
            check(f"{name}.{c}: integer", frames["polars"].schema[c].is_integer() and pd.api.types.is_integer_dtype(frames["pandas"][c]), frames["polars"].schema.get(c))
        for c in t.get("category", []):
            check(f"{name}.{c}: categorical", isinstance(frames["pandas"][c].dtype, pd.CategoricalDtype) and pa.types.is_dictionary(schema.field(c).type), frames["pandas"][c].dtype)
        for c in t.get("list", []):
            check(f"{name}.{c}: a list", isinstance(frames["polars"].schema[c], pl.List) and pa.types.is_large_list(schema.field(c).type) or pa.types.is_list(schema.field(c).type), schema.field(c).type)
    for c in spec.get("csv", []):
        parquet = pl.read_parquet(c["parquet"])
        want = {k: (pl.String if isinstance(v, (pl.Enum, pl.Categorical)) else v) for k, v in parquet.schema.items()}
        # Integers: a CSV says nothing of width; any integer type matches.
        norm = lambda d: "int" if d.is_integer() else d
        got_pl = pl.read_csv(c["csv"]).schema
        check(f"{c['csv']}: polars infers the Parquet's types", {k: norm(v) for k, v in got_pl.items()} == {k: norm(v) for k, v in want.items()}, {k: (v, got_pl.get(k)) for k, v in want.items() if norm(got_pl.get(k, pl.Null)) != norm(v)})
        got_pd = pd.read_csv(c["csv"])
        floats = [k for k, v in want.items() if v.is_float()]
        check(f"{c['csv']}: pandas reads floats as floats", all(pd.api.types.is_float_dtype(got_pd[k]) for k in floats), [k for k in floats if not pd.api.types.is_float_dtype(got_pd[k])])
        got_db = duckdb.sql(f"select * from read_csv('{c['csv']}')").pl().schema
        check(f"{c['csv']}: DuckDB reads floats as floats", all(got_db[k].is_float() for k in floats), [k for k in floats if not got_db[k].is_float()])
        bools = [k for k, v in want.items() if v == pl.Boolean]
        check(f"{c['csv']}: flags as booleans", all(got_pl[k] == pl.Boolean and got_db[k] == pl.Boolean for k in bools), bools)
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


main()
