#!/usr/bin/env python3
"""Leftovers of killed runs never look like data to Parquet readers.

Usage: check_leftovers.py OUT_DIR BIMANUS_BINARY

Copies the finished dataset OUT_DIR aside and plants what a run killed during the final
normalisation leaves: a whole normalised pairs file staged under `.staging/<host>/<pid>/`
(for a dead pid of two hosts, `ci-host-a` and `ci-host-b`), and a temporary file inside a table
folder as older versions left it (`pairs/object=<id>/part-0.tmp.<pid>`). Then it checks:

- `pd.read_parquet(copy / "pairs")`, the example in docs/output.md, ignores the staged file (no duplicate
  pair ids, the same row count as the original);
- `bimanus merge` (with BIMANUS_HOSTNAME=ci-host-a) removes host a's dead staging and the old
  temporary file, keeps host b's staging (another node's files are never touched), and pandas
  then reads the original rows again.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

DEAD_PID = "4294967294"  # above any Linux pid_max


def pairs_rows(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "pairs")


def main() -> int:
    out, binary = Path(sys.argv[1]), sys.argv[2]
    failures: list[str] = []
    original = pairs_rows(out)
    if original.empty:
        print(f"{out}: no pairs rows: the check is vacuous", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "out"
        shutil.copytree(out, copy)
        part = next((copy / "pairs").glob("object=*/part-0.parquet"))
        staged = {}
        for host in ("ci-host-a", "ci-host-b"):
            d = copy / ".staging" / host / DEAD_PID
            d.mkdir(parents=True)
            staged[host] = d / f"pairs~{part.parent.name}~part-0.parquet"
            shutil.copy(part, staged[host])
        df = pairs_rows(copy)
        if len(df) != len(original) or df["pair_id"].duplicated().any():
            failures.append(f"staged files read as data: {len(df)} rows, {len(original)} expected")
        legacy = part.parent / f"part-0.tmp.{DEAD_PID}"
        shutil.copy(part, legacy)
        env = dict(os.environ, BIMANUS_HOSTNAME="ci-host-a")
        r = subprocess.run([binary, "merge", str(copy)], env=env, capture_output=True, text=True)
        if r.returncode != 0:
            failures.append(f"bimanus merge exited {r.returncode}: {r.stdout}{r.stderr}")
        if staged["ci-host-a"].parent.exists():
            failures.append("merge on ci-host-a kept its own host's dead staging")
        if not staged["ci-host-b"].exists():
            failures.append("merge on ci-host-a removed ci-host-b's staging")
        if legacy.exists():
            failures.append(f"merge kept the old temporary file {legacy.name}")
        df = pairs_rows(copy)
        if len(df) != len(original) or df["pair_id"].duplicated().any():
            failures.append(f"after merge pandas reads {len(df)} rows, {len(original)} expected")
    for f in failures:
        print("FAIL:", f, file=sys.stderr)
    if not failures:
        print(f"leftovers: staged and old temporary files ignored or removed; {len(original)} pairs rows, no duplicates")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
