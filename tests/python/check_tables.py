#!/usr/bin/env python3
"""Check a bimanus run directory with three independent Parquet readers.

Usage: check_tables.py OUT_DIR [--allow-incomplete]

Every table under OUT_DIR (objects, grasps, contacts, enclosed_points, and pairs when
present) is loaded with polars (scan_parquet + hive partitioning), pyarrow.dataset / pandas
and DuckDB (read_parquet + hive partitioning). The script asserts that the readers agree on
row counts and column values, that required columns exist with the documented types, that
ids are unique and references resolve, that every completed object has its files and that
the manifest carries the fields a reader needs. All failures are collected and printed; the
exit status is 1 when there is any.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.dataset as pads

REQUIRED_TABLES = ["objects", "grasps", "contacts", "enclosed_points"]
OPTIONAL_TABLES = ["pairs"]
PARTITION_COL = "object"  # hive key: <table>/object=<id>/part-*.parquet
FULL_COMPARE_MAX_ROWS = 500_000

F32, F64, U32, UTF8, BOOL = pa.float32(), pa.float64(), pa.uint32(), "utf8", pa.bool_()


def fixed(t, n):
    return ("fixed", t, n)


def varlist(t):
    return ("list", t)


# Required columns and their Arrow types (what the writer must produce).
SCHEMAS = {
    "objects": {"object_id": UTF8},
    "grasps": {
        "grasp_id": UTF8,
        "object_id": UTF8,
        "side": UTF8,
        "palm_position_m": fixed(F32, 3),
        "palm_orientation_xyzw": fixed(F32, 4),
        "joint_values_rad": varlist(F32),
        "shape_complementarity": F32,
        "method": UTF8,
        "enclosed_count": U32,
    },
    "contacts": {
        "object_id": UTF8,
        "grasp_id": UTF8,
        "position_m": fixed(F64, 3),
        "normal_inward": fixed(F64, 3),
    },
    "enclosed_points": {"object_id": UTF8, "grasp_id": UTF8},
    "pairs": {
        "pair_id": UTF8,
        "object_id": UTF8,
        "right_grasp_id": UTF8,
        "left_grasp_id": UTF8,
    },
}

# Columns whose values the three readers must agree on (first ones form the sort key).
COMPARE = {
    "objects": ["object_id"],
    "grasps": ["grasp_id", "side", "method", "enclosed_count", "shape_complementarity",
               "palm_position_m", "joint_values_rad"],
    "contacts": ["grasp_id", "point_index", "link", "position_m", "normal_inward"],
    "enclosed_points": ["grasp_id", "point_index", "position_m"],
    "pairs": ["pair_id", "right_grasp_id", "left_grasp_id", "palm_distance_m", "fc_residual",
              "sigma_min", "torque_t"],
}

failures: list[str] = []
notes: list[str] = []


def fail(msg: str) -> None:
    failures.append(msg)
    print(f"FAIL: {msg}", file=sys.stderr)


def type_ok(actual: pa.DataType, want) -> bool:
    if want == UTF8:
        return pa.types.is_string(actual) or pa.types.is_large_string(actual)
    if isinstance(want, tuple) and want[0] == "fixed":
        return (pa.types.is_fixed_size_list(actual) and actual.list_size == want[2]
                and actual.value_type == want[1])
    if isinstance(want, tuple) and want[0] == "list":
        return ((pa.types.is_list(actual) or pa.types.is_large_list(actual))
                and actual.value_type == want[1])
    return actual == want


def describe(want) -> str:
    if want == UTF8:
        return "utf8"
    if isinstance(want, tuple) and want[0] == "fixed":
        return f"fixed_size_list<{want[1]}>[{want[2]}]"
    if isinstance(want, tuple) and want[0] == "list":
        return f"list<{want[1]}>"
    return str(want)


def norm(v):
    """A reader-independent, hashable, exactly comparable form of one cell."""
    if v is None:
        return None
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple(norm(x) for x in v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else v
    return v


def rows_of(columns: dict[str, list]) -> list[tuple]:
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    return sorted(
        (tuple(norm(columns[c][i]) for c in names) for i in range(n)),
        key=lambda r: tuple("" if x is None else str(x) for x in r[:3]),
    )


def compacted_objects(out: Path) -> dict:
    """Per table, the objects whose rows the compacted files in place hold (`_compaction.json`,
    written by `bimanus compact`); empty for a dataset never compacted."""
    index = out / "_compaction.json"
    if not index.is_file():
        return {}
    tables = json.loads(index.read_text())["tables"]
    return {t: set(g["current"]["objects"]) for t, g in tables.items()}


def load_table(out: Path, table: str):
    """Loads one table with every reader; returns a dict of what each reader saw."""
    glob = f"{out}/{table}/**/*.parquet"
    seen = {}

    lf = pl.scan_parquet(glob, hive_partitioning=True)
    pdf = lf.collect()
    seen["polars"] = pdf

    dset = pads.dataset(out / table, format="parquet", partitioning="hive")
    seen["pyarrow_schema"] = dset.schema
    seen["pyarrow"] = dset.to_table()

    seen["pandas"] = pd.read_parquet(out / table)

    con = duckdb.connect()
    rel = con.sql(f"SELECT * FROM read_parquet('{glob}', hive_partitioning=true)")
    seen["duckdb_types"] = dict(zip(rel.columns, [str(t) for t in rel.types]))
    seen["duckdb_count"] = con.sql(
        f"SELECT count(*) FROM read_parquet('{glob}', hive_partitioning=true)").fetchall()[0][0]
    seen["duckdb_con"] = con
    seen["glob"] = glob
    return seen


def check_readers_agree(table: str, seen) -> None:
    pdf, at, pnd = seen["polars"], seen["pyarrow"], seen["pandas"]
    counts = {"polars": pdf.height, "pyarrow": at.num_rows, "pandas": len(pnd),
              "duckdb": seen["duckdb_count"]}
    if len(set(counts.values())) != 1:
        fail(f"{table}: readers disagree on row count: {counts}")
        return
    for reader, cols in [("polars", pdf.columns), ("pyarrow", at.column_names),
                         ("pandas", list(pnd.columns)), ("duckdb", list(seen["duckdb_types"]))]:
        if PARTITION_COL not in cols:
            fail(f"{table}: {reader} did not expose the hive partition column '{PARTITION_COL}'")

    cols = [c for c in COMPARE[table] if c in pdf.columns]
    if not cols or pdf.height == 0:
        return
    con, glob = seen["duckdb_con"], seen["glob"]
    if pdf.height > FULL_COMPARE_MAX_ROWS:
        # Large table: compare per-column checksums of the numeric columns instead.
        num = [c for c in cols if pdf.schema[c].is_numeric()]
        for c in num:
            sums = {
                "polars": float(pdf[c].cast(pl.Float64).sum()),
                "pyarrow": float(pa.compute.sum(at[c].cast(pa.float64())).as_py()),
                "pandas": float(pnd[c].astype("float64").sum()),
                "duckdb": float(con.sql(f"SELECT sum({c}::DOUBLE) FROM read_parquet('{glob}', "
                                        f"hive_partitioning=true)").fetchall()[0][0]),
            }
            ref = sums["polars"]
            if any(abs(v - ref) > 1e-9 * max(1.0, abs(ref)) for v in sums.values()):
                fail(f"{table}.{c}: readers disagree on the column sum: {sums}")
        return
    sel = ", ".join(cols)
    dd = con.sql(f"SELECT {sel} FROM read_parquet('{glob}', hive_partitioning=true)").fetchall()
    versions = {
        "polars": rows_of({c: pdf[c].to_list() for c in cols}),
        "pyarrow": rows_of({c: at[c].to_pylist() for c in cols}),
        "pandas": rows_of({c: list(pnd[c]) for c in cols}),
        "duckdb": rows_of({c: [r[i] for r in dd] for i, c in enumerate(cols)}),
    }
    ref = versions["polars"]
    for reader, rows in versions.items():
        if rows != ref:
            bad = next(i for i, (a, b) in enumerate(zip(ref, rows)) if a != b) \
                if len(rows) == len(ref) else None
            fail(f"{table}: {reader} values differ from polars in columns {cols}"
                 + (f" (first differing row: polars {ref[bad]} vs {reader} {rows[bad]})"
                    if bad is not None else ""))

    # The partition key must equal the object_id column.
    if "object_id" in pdf.columns and PARTITION_COL in pdf.columns:
        mism = pdf.filter(pl.col("object_id") != pl.col(PARTITION_COL).cast(pl.String))
        if mism.height:
            fail(f"{table}: {mism.height} rows whose object_id differs from the "
                 f"'{PARTITION_COL}=' directory they live in")


def check_schema(table: str, seen) -> None:
    schema: pa.Schema = seen["pyarrow_schema"]
    for col, want in SCHEMAS[table].items():
        if col not in schema.names:
            fail(f"{table}: missing required column '{col}'")
            continue
        actual = schema.field(col).type
        if not type_ok(actual, want):
            fail(f"{table}.{col}: type {actual}, expected {describe(want)}")
    # Fixed-size lists: DuckDB reads them back as lists; every list must have the right length.
    pdf = seen["polars"]
    for col, want in SCHEMAS[table].items():
        if isinstance(want, tuple) and want[0] == "fixed" and col in pdf.columns and pdf.height:
            dt = pdf.schema[col]
            lens = (pdf[col].cast(pl.List(dt.inner)) if isinstance(dt, pl.Array)
                    else pdf[col]).list.len()
            if lens.min() != want[2] or lens.max() != want[2]:
                fail(f"{table}.{col}: list lengths {lens.min()}..{lens.max()}, expected {want[2]}")


def unique(table: str, df: pl.DataFrame, col: str) -> None:
    if col in df.columns:
        dup = df.group_by(col).len().filter(pl.col("len") > 1)
        if dup.height:
            fail(f"{table}.{col}: {dup.height} duplicated ids, e.g. {dup[col][0]!r}")


def references(table: str, df: pl.DataFrame, col: str, ids: set, target: str) -> None:
    if ids is not None and col in df.columns:  # None: the target table did not load
        missing = set(df[col].unique().to_list()) - ids
        if missing:
            fail(f"{table}.{col}: {len(missing)} ids not in {target}, e.g. {sorted(missing)[0]!r}")


def main(argv: list[str]) -> int:
    args = [a for a in argv[1:] if not a.startswith("--")]
    allow_incomplete = "--allow-incomplete" in argv
    if len(args) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(args[0])
    if not out.is_dir():
        print(f"FAIL: {out} is not a directory", file=sys.stderr)
        return 1

    # Manifest.
    manifest = {}
    mpath = out / "manifest.json"
    if not mpath.is_file():
        fail("manifest.json missing")
    else:
        try:
            manifest = json.loads(mpath.read_text())
        except json.JSONDecodeError as e:
            fail(f"manifest.json is not valid JSON: {e}")
    if manifest:
        if not isinstance(manifest.get("seed"), int):
            fail(f"manifest: 'seed' missing or not an integer ({manifest.get('seed')!r})")
        if not isinstance(manifest.get("schedule_text"), str):
            fail("manifest: 'schedule_text' missing or not a string")
        for side in ("right", "left"):
            order = manifest.get("hands", {}).get(side, {}).get("joint_order")
            if side == "right" or order is not None:
                if not (isinstance(order, list) and order and all(isinstance(j, str) for j in order)):
                    fail(f"manifest: hands.{side}.joint_order missing or not a list of names")

    # Load every table with every reader.
    tables = {}
    for table in REQUIRED_TABLES + OPTIONAL_TABLES:
        if not (out / table).is_dir():
            if table in REQUIRED_TABLES:
                fail(f"table '{table}' missing ({out / table})")
            continue
        if not list((out / table).rglob("*.parquet")):
            fail(f"table '{table}' has no Parquet files")
            continue
        try:
            seen = load_table(out, table)
        except Exception as e:  # noqa: BLE001 - any reader error is a failure
            fail(f"{table}: a reader could not load it: {type(e).__name__}: {e}")
            continue
        check_schema(table, seen)
        try:
            check_readers_agree(table, seen)
        except Exception as e:  # noqa: BLE001
            fail(f"{table}: comparing readers failed: {type(e).__name__}: {e}")
        tables[table] = seen["polars"]

    objects = tables.get("objects")
    grasps = tables.get("grasps")
    contacts = tables.get("contacts")
    enclosed = tables.get("enclosed_points")
    pairs = tables.get("pairs")

    # Objects: one row each, unique ids.
    if objects is not None and "object_id" in objects.columns:
        unique("objects", objects, "object_id")
        per_part = objects.group_by(PARTITION_COL).len().filter(pl.col("len") != 1)
        if per_part.height:
            fail(f"objects: {per_part.height} partitions without exactly one row")
    object_ids = set(objects["object_id"].to_list()) if objects is not None else None

    # Grasps.
    grasp_ids, grasp_side = None, {}
    if grasps is not None and {"grasp_id", "side", "method"} <= set(grasps.columns):
        unique("grasps", grasps, "grasp_id")
        grasp_ids = set(grasps["grasp_id"].to_list())
        grasp_side = dict(zip(grasps["grasp_id"].to_list(), grasps["side"].to_list()))
        bad = set(grasps["side"].unique().to_list()) - {"right", "left"}
        if bad:
            fail(f"grasps.side: unexpected values {sorted(bad)}")
        bad = set(grasps["method"].unique().to_list()) - {"pso", "close_until_contact"}
        if bad:
            fail(f"grasps.method: unexpected values {sorted(bad)}")
        references("grasps", grasps, "object_id", object_ids, "objects")
        if "joint_values_rad" in grasps.columns and manifest:
            for side in ("right", "left"):
                order = manifest.get("hands", {}).get(side, {}).get("joint_order")
                if isinstance(order, list):
                    lens = grasps.filter(pl.col("side") == side)["joint_values_rad"].list.len()
                    if lens.len() and (lens.min() != len(order) or lens.max() != len(order)):
                        fail(f"grasps.joint_values_rad ({side}): lengths {lens.min()}..{lens.max()}"
                             f", manifest joint_order has {len(order)}")
        if "palm_orientation_xyzw" in grasps.columns and grasps.height:
            q = np.asarray(grasps["palm_orientation_xyzw"].to_list(), dtype=np.float64)
            err = np.abs(np.linalg.norm(q, axis=1) - 1.0).max()
            if err > 1e-4:
                fail(f"grasps.palm_orientation_xyzw: not unit quaternions (max |1-|q|| {err:.2e})")
        if objects is not None and {"grasps_right", "grasps_left"} <= set(objects.columns):
            cnt = grasps.group_by("object_id", "side").len()
            for oid, gr, gl in objects.select("object_id", "grasps_right", "grasps_left").iter_rows():
                for side, want in (("right", gr), ("left", gl)):
                    got = cnt.filter((pl.col("object_id") == oid) & (pl.col("side") == side))["len"]
                    got = int(got[0]) if got.len() else 0
                    if got != want:
                        fail(f"objects.grasps_{side} for {oid} is {want}, grasps table has {got}")

    # Contacts.
    if contacts is not None and "grasp_id" in contacts.columns:
        references("contacts", contacts, "grasp_id", grasp_ids, "grasps")
        references("contacts", contacts, "object_id", object_ids, "objects")
        if "normal_inward" in contacts.columns and contacts.height:
            n = np.asarray(contacts["normal_inward"].to_list(), dtype=np.float64)
            err = np.abs(np.linalg.norm(n, axis=1) - 1.0)
            if err.max() > 1e-6:
                fail(f"contacts.normal_inward: {(err > 1e-6).sum()} normals not unit "
                     f"(max |1-|n|| {err.max():.2e})")
            for col in ("position_m", "normal_inward"):
                a = np.asarray(contacts[col].to_list(), dtype=np.float64)
                if not np.isfinite(a).all():
                    fail(f"contacts.{col}: non-finite values")
        if "side" in contacts.columns and grasp_side:
            wrong = sum(1 for g, s in zip(contacts["grasp_id"].to_list(), contacts["side"].to_list())
                        if g in grasp_side and grasp_side[g] != s)
            if wrong:
                fail(f"contacts.side: {wrong} rows whose side differs from their grasp's")
        if grasps is not None and "contact_count" in grasps.columns:
            _count_matches("contacts", contacts, grasps, "contact_count")

    # Enclosed points.
    if enclosed is not None and "grasp_id" in enclosed.columns:
        references("enclosed_points", enclosed, "grasp_id", grasp_ids, "grasps")
        if grasps is not None and "enclosed_count" in grasps.columns:
            _count_matches("enclosed_points", enclosed, grasps, "enclosed_count")

    # Pairs.
    if pairs is not None:
        unique("pairs", pairs, "pair_id")
        references("pairs", pairs, "object_id", object_ids, "objects")
        for col, side in (("right_grasp_id", "right"), ("left_grasp_id", "left")):
            if col in pairs.columns:
                references("pairs", pairs, col, grasp_ids, "grasps")
                wrong = sum(1 for g in pairs[col].to_list() if g in grasp_side and grasp_side[g] != side)
                if wrong:
                    fail(f"pairs.{col}: {wrong} ids point to a grasp whose side is not {side}")

    # Completion markers: every completed object has its files in every table.
    markers = sorted(p.stem for p in (out / "_complete").glob("*.json")) \
        if (out / "_complete").is_dir() else []
    if not markers:
        fail("no completion markers in _complete/")
    present = [t for t in REQUIRED_TABLES + OPTIONAL_TABLES if (out / t).is_dir()]
    compacted = compacted_objects(out)
    for oid in markers:
        for t in present:
            hive = list((out / t / f"{PARTITION_COL}={oid}").glob("*.parquet"))
            flat = (out / t / f"{PARTITION_COL}-{oid}.parquet").is_file()
            if not (hive or flat or oid in compacted.get(t, set())):
                fail(f"object {oid} is marked complete but {t}/{PARTITION_COL}={oid}/ has no files, "
                     f"and no compacted file holds its rows")
        if object_ids and oid not in object_ids:
            fail(f"object {oid} is marked complete but has no row in objects")
    unmarked = sorted((object_ids or set()) - set(markers))
    if unmarked:
        msg = f"objects with files but no completion marker: {unmarked}"
        if allow_incomplete:
            notes.append(msg)
        else:
            fail(msg)

    # Summary.
    print(f"check_tables: {out}")
    for t in REQUIRED_TABLES + OPTIONAL_TABLES:
        if t in tables:
            print(f"  {t:16s} {tables[t].height:9d} rows  (polars = pyarrow = pandas = duckdb)"
                  if not any(f.startswith(f"{t}:") and "row count" in f for f in failures)
                  else f"  {t:16s} row counts disagree")
        elif t in OPTIONAL_TABLES:
            print(f"  {t:16s} (absent)")
    print(f"  complete objects: {len(markers)} ({', '.join(markers)})")
    for n_ in notes:
        print(f"  note: {n_}")
    if failures:
        print(f"check_tables: {len(failures)} failure(s):", file=sys.stderr)
        for f in failures:
            print(f"  - {f}", file=sys.stderr)
        return 1
    print("check_tables: OK")
    return 0


def _count_matches(table: str, df: pl.DataFrame, grasps: pl.DataFrame, count_col: str) -> None:
    got = df.group_by("grasp_id").len()
    j = grasps.select("grasp_id", count_col).join(got, on="grasp_id", how="left").with_columns(
        pl.col("len").fill_null(0))
    bad = j.filter(pl.col("len") != pl.col(count_col).cast(pl.UInt32))
    if bad.height:
        r = bad.row(0, named=True)
        fail(f"grasps.{count_col} disagrees with the {table} table for {bad.height} grasps, "
             f"e.g. {r['grasp_id']}: {r[count_col]} vs {r['len']} rows")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
