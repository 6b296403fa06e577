#!/usr/bin/env python3
"""Files, bytes and bytes per pair of each table of a bimanus dataset, and per column of the
largest tables (compressed bytes in the Parquet column chunks).

    python tools/dataset_bytes.py OUT [--columns] [--json]
"""
import argparse
import json
import pathlib
import sys

import pyarrow.parquet as pq

TABLES = ["objects", "grasps", "contacts", "enclosed_points", "pairs"]


def table_files(root, table):
    base = root / table
    return sorted(p for p in base.rglob("*.parquet") if not any(part.startswith((".", "_")) for part in p.relative_to(base).parts))


def figures(root, columns):
    out = {}
    pairs = sum(pq.ParquetFile(f).metadata.num_rows for f in table_files(root, "pairs"))
    for t in TABLES:
        files = table_files(root, t)
        size = sum(f.stat().st_size for f in files)
        rows = 0
        per_column = {}
        for f in files:
            md = pq.ParquetFile(f).metadata
            rows += md.num_rows
            if columns:
                for g in range(md.num_row_groups):
                    rg = md.row_group(g)
                    for c in range(rg.num_columns):
                        cc = rg.column(c)
                        name = cc.path_in_schema.split(".")[0]
                        per_column[name] = per_column.get(name, 0) + cc.total_compressed_size
        out[t] = {
            "files": len(files),
            "bytes": size,
            "rows": rows,
            "bytes_per_pair": size / pairs if pairs else None,
        }
        if columns:
            out[t]["column_bytes"] = dict(sorted(per_column.items(), key=lambda kv: -kv[1]))
    out["_total"] = {
        "files": sum(v["files"] for v in out.values()),
        "bytes": sum(v["bytes"] for v in out.values()),
        "pairs": pairs,
    }
    out["_total"]["bytes_per_pair"] = out["_total"]["bytes"] / pairs if pairs else None
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--columns", action="store_true", help="also give the compressed bytes per column")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if not (a.out / "_complete").is_dir():
        sys.exit(f"{a.out}: not a bimanus dataset (no _complete/)")
    f = figures(a.out, a.columns)
    if a.json:
        print(json.dumps(f, indent=1))
        return
    print(f"{'table':<16}{'files':>8}{'bytes':>12}{'rows':>10}{'B/pair':>10}")
    for t in TABLES + ["_total"]:
        v = f[t]
        bpp = f"{v['bytes_per_pair']:.0f}" if v.get("bytes_per_pair") is not None else "-"
        print(f"{t:<16}{v['files']:>8}{v['bytes']:>12}{v.get('rows', v.get('pairs')):>10}{bpp:>10}")
        for c, b in list(v.get("column_bytes", {}).items())[:8]:
            print(f"    {c:<34}{b:>10}")


if __name__ == "__main__":
    main()
