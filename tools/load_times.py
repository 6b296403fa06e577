#!/usr/bin/env python3
"""Seconds to load every row of a table of a bimanus dataset into polars, pyarrow, pandas and
DuckDB (the median of three loads, page cache warm), as JSON.

    python tools/load_times.py OUT [--table pairs] [--repeat 3]
"""
import argparse
import json
import statistics
import time

import duckdb
import pandas as pd
import polars as pl
import pyarrow.parquet as pq


def loaders(d):
    return {
        "polars": lambda: pl.scan_parquet(d).collect().height,
        "pyarrow": lambda: pq.read_table(d).num_rows,
        "pandas": lambda: len(pd.read_parquet(d)),
        "duckdb": lambda: duckdb.connect()
        .sql(f"SELECT * FROM read_parquet('{d}/**/*.parquet', hive_partitioning=true)")
        .to_arrow_table()
        .num_rows,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--table", default="pairs")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    result = {}
    for name, load in loaders(f"{a.out}/{a.table}").items():
        times, rows = [], None
        for _ in range(a.repeat):
            t = time.perf_counter()
            rows = load()
            times.append(time.perf_counter() - t)
        result[name] = {"seconds": round(statistics.median(times), 4), "rows": rows}
    print(json.dumps(result))


if __name__ == "__main__":
    main()
