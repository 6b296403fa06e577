#!/usr/bin/env python3
"""Checks that two bimanus datasets give the same frame of every table in each reader
(polars, pandas, pyarrow, DuckDB), row for row: the same columns, the same values in the same
order, and the same dtypes. Used to compare a dataset with its compacted copy (issue 31), and a
dataset with one written by an older encoding.

    python tests/python/check_same_frames.py BEFORE AFTER

One dtype difference is expected and reported, not failed: the `object` column, which hive
partitioning gives a never-compacted dataset, is a dictionary in compacted files; pandas and
pyarrow read both as a dictionary (category), DuckDB both as VARCHAR, but polars reads the
hive column as String and the dictionary as Categorical. Values are compared after casting
both to text. Exit status 1 on any other difference.
"""
import sys

import duckdb
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

TABLES = ["objects", "grasps", "contacts", "enclosed_points", "pairs"]
EXPECTED = {("polars", "object")}


def readers(root, table):
    d = f"{root}/{table}"
    return {
        "polars": lambda: pl.scan_parquet(d).collect(),
        "pandas": lambda: pd.read_parquet(d),
        "pyarrow": lambda: pq.read_table(d),
        "duckdb": lambda: duckdb.connect()
        .sql(f"SELECT * FROM read_parquet('{d}/**/*.parquet', hive_partitioning=true)")
        .to_arrow_table(),
    }


def as_arrow(frame):
    if isinstance(frame, pl.DataFrame):
        return frame.to_arrow()
    if isinstance(frame, pd.DataFrame):
        return pa.Table.from_pandas(frame, preserve_index=False)
    if hasattr(frame, "read_all"):
        return frame.read_all()
    return frame


def dtypes(frame):
    if isinstance(frame, pl.DataFrame):
        return {c: str(t) for c, t in frame.schema.items()}
    if isinstance(frame, pd.DataFrame):
        return {c: str(t) for c, t in frame.dtypes.items()}
    t = as_arrow(frame)
    return {f.name: str(f.type) for f in t.schema}


def plain(column):
    """A column comparable across encodings: dictionaries decoded, in Python values."""
    if pa.types.is_dictionary(column.type):
        column = column.cast(column.type.value_type)
    return column.to_pylist()


def same_values(a, b):
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x != y and not (x != x and y != y):  # NaN == NaN here
            if isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
                if all(p == q or (p != p and q != q) for p, q in zip(x, y)):
                    continue
            return False
    return True


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    before, after = sys.argv[1:]
    failures = []
    for table in TABLES:
        ra, rb = readers(before, table), readers(after, table)
        for name in ra:
            fa, fb = ra[name](), rb[name]()
            ta, tb = as_arrow(fa), as_arrow(fb)
            if ta.column_names != tb.column_names:
                failures.append(f"{table}/{name}: columns {ta.column_names} vs {tb.column_names}")
                continue
            if ta.num_rows != tb.num_rows:
                failures.append(f"{table}/{name}: {ta.num_rows} rows vs {tb.num_rows}")
                continue
            da, db = dtypes(fa), dtypes(fb)
            for c in ta.column_names:
                if da[c] != db[c]:
                    note = f"{table}/{name}: `{c}` is {da[c]} before, {db[c]} after"
                    if (name, c) in EXPECTED:
                        print(f"expected: {note}")
                    else:
                        failures.append(note)
                if not same_values(plain(ta.column(c)), plain(tb.column(c))):
                    failures.append(f"{table}/{name}: values of `{c}` differ")
            print(f"{table:<16}{name:<8}{ta.num_rows:>8} rows  {len(ta.column_names)} columns")
    for f in failures:
        print("FAIL", f)
    print(f"{len(failures)} differences")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
