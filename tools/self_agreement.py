#!/usr/bin/env python3
"""Shake-verdict agreement between datasets of the same objects, seed and grasps that differ
in their `[shake_test]` settings (a finer solver, a shorter timestep): how far the default's
verdicts depend on the solver.

    tools/self_agreement.py REFERENCE OTHER [OTHER ...] [--json out.json]

Pairs are matched by `pair_id`; only pairs shaken in both count. Prints, per OTHER, the
agreement, Cohen's kappa, the confusion table (reference pass/fail against other pass/fail)
and both pass rates; exits 1 when two datasets share no shaken pair.
"""
import argparse
import json
import sys

import pyarrow.dataset as ds


def verdicts(path):
    table = ds.dataset(f"{path}/pairs", format="parquet", partitioning="hive").to_table(
        columns=["pair_id", "shake_tested", "shake_passed"]
    )
    rows = table.to_pydict()
    return {
        p: passed
        for p, tested, passed in zip(rows["pair_id"], rows["shake_tested"], rows["shake_passed"])
        if tested
    }


def compare(reference, other):
    common = sorted(set(reference) & set(other))
    n = len(common)
    table = {(a, b): 0 for a in (True, False) for b in (True, False)}
    for p in common:
        table[(reference[p], other[p])] += 1
    agree = table[(True, True)] + table[(False, False)]
    if n == 0:
        return None
    po = agree / n
    ref_pass = (table[(True, True)] + table[(True, False)]) / n
    other_pass = (table[(True, True)] + table[(False, True)]) / n
    pe = ref_pass * other_pass + (1 - ref_pass) * (1 - other_pass)
    kappa = (po - pe) / (1 - pe) if pe < 1 else 1.0
    return {
        "pairs": n,
        "agreement": po,
        "kappa": kappa,
        "reference_pass_rate": ref_pass,
        "other_pass_rate": other_pass,
        "both_pass": table[(True, True)],
        "reference_only": table[(True, False)],
        "other_only": table[(False, True)],
        "both_fail": table[(False, False)],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reference")
    ap.add_argument("others", nargs="+")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    reference = verdicts(args.reference)
    results = {}
    print(f"{'dataset':40s} {'pairs':>6s} {'agree':>7s} {'kappa':>6s} {'ref pass':>8s} {'pass':>6s}  ref-only  other-only")
    for other in args.others:
        r = compare(reference, verdicts(other))
        if r is None:
            print(f"{other}: no pair shaken in both datasets", file=sys.stderr)
            sys.exit(1)
        results[other] = r
        print(
            f"{other:40s} {r['pairs']:6d} {100 * r['agreement']:6.1f}% {r['kappa']:6.3f} "
            f"{100 * r['reference_pass_rate']:7.1f}% {100 * r['other_pass_rate']:5.1f}%  {r['reference_only']:8d}  {r['other_only']:10d}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"reference": args.reference, "results": results}, f, indent=2)


if __name__ == "__main__":
    main()
