#!/usr/bin/env python3
"""Independent numpy recomputation of the bimanual metrics of a bimanus run.

Usage: check_metrics.py OUT_DIR

For every row of the `pairs` table the contact list is rebuilt from the `contacts` table
(the right grasp's rows, then the left grasp's, each in contacts-table row order), checked
against the pair's own contact_positions_m / contact_normals_inward, and every metric of
DESIGN.md section 3 is recomputed and compared:

  G (6 x 3N), block i = [I3 ; [p_i]x];  c = stacked inward normals
  fc_residual = ||G c||_2, fc_residual_sq = its square
  ggt_min_eigenvalue = smallest eigenvalue of G G^T (numpy eigh)
  force_closure_ok = min_eig >= 0.01
  sigma_min = sqrt(max(0, min_eig)), exactly 0 when min_eig <= 1e-12 * max_eig
  inv_sigma_max = 1 / sqrt(max_eig) (the published code's "dexterity")
  v = unit eigenvector for max_eig (the force ellipsoid's major axis), sign fixed so that its
      largest-|.| component is positive (components within 1e-9 of the largest tie; lowest
      index wins); torque_minor_* the same for min_eig
  torque_t = 0.5 + 0.5 * v[2] / ||v[0:3]|| (0.5 when ||v[0:3]|| < 1e-12)
  torque_t_sign_free = |v[2]| / ||v[0:3]|| (0 then)

Tolerances: rel 1e-9, abs 1e-12 near zero. The eigenvector (and the torque values derived
from it) are compared after applying the sign rule to the stored vector, and skipped when
the eigenvalue is within 1e-9 relative of its neighbour, or both at rounding level of zero
(within 1e-12 * max_eig): a degenerate eigenspace, counted and reported. The
eigenvector tolerance widens with the conditioning of the eigenvector, 1e-13 * max_eig /
eigengap, as no implementation can do better. With no `pairs` table it prints
"no pairs table: skipped" and exits 0.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

REL, ABS = 1e-9, 1e-12
EPS_FC = 0.01
RANK_REL = 1e-12
TIE = 1e-9
DEGENERATE_REL = 1e-9

PAIR_COLS = ["pair_id", "object_id", "right_grasp_id", "left_grasp_id", "contacts_right",
             "contacts_left", "fc_residual", "fc_residual_sq", "ggt_min_eigenvalue",
             "force_closure_ok", "sigma_min", "torque_eigenvector", "torque_t",
             "torque_t_sign_free", "torque_minor_eigenvector", "torque_minor_t",
             "torque_minor_t_sign_free", "inv_sigma_max", "contact_positions_m",
             "contact_normals_inward"]
NORMALISED_COLS = ["q_force_closure", "q_dexterity", "q_torque", "score"]


def close(a: float, b: float, rel: float = REL, abs_: float = ABS) -> bool:
    return abs(a - b) <= max(rel * max(abs(a), abs(b)), abs_)


def skew(p: np.ndarray) -> np.ndarray:
    x, y, z = p
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def grasp_matrix(P: np.ndarray) -> np.ndarray:
    G = np.zeros((6, 3 * len(P)))
    for i, p in enumerate(P):
        G[0:3, 3 * i:3 * i + 3] = np.eye(3)
        G[3:6, 3 * i:3 * i + 3] = skew(p)
    return G


def sign_rule(v: np.ndarray) -> np.ndarray:
    a = np.abs(v)
    k = int(np.nonzero(a >= a.max() - TIE)[0][0])
    return -v if v[k] < 0 else v


def torque(v: np.ndarray) -> tuple[float, float]:
    nf = float(np.linalg.norm(v[0:3]))
    if nf < 1e-12:
        return 0.5, 0.0
    return 0.5 + 0.5 * v[2] / nf, abs(v[2]) / nf


def metrics(P: np.ndarray, C: np.ndarray) -> dict:
    G = grasp_matrix(P)
    Gc = G @ C.reshape(-1)
    fc = float(np.linalg.norm(Gc))
    w, V = np.linalg.eigh(G @ G.T)
    min_eig, max_eig = float(w[0]), float(w[-1])
    sigma = 0.0 if min_eig <= RANK_REL * max_eig else float(np.sqrt(max(0.0, min_eig)))
    out = dict(fc_residual=fc, fc_residual_sq=fc * fc, ggt_min_eigenvalue=min_eig,
               force_closure_ok=min_eig >= EPS_FC, sigma_min=sigma, max_eig=max_eig,
               inv_sigma_max=1.0 / np.sqrt(max_eig) if max_eig > 0 else 0.0)
    for prefix, k, other in (("torque", -1, -2), ("torque_minor", 0, 1)):
        v = sign_rule(V[:, k])
        t, tsf = torque(v)
        gap = float(abs(w[k] - w[other]))
        out[f"{prefix}_eigenvector"] = v
        out[f"{prefix}_t"], out[f"{prefix}_t_sign_free"] = t, tsf
        out[f"{prefix}_gap"] = gap
        # Within 1e-9 relative; eigenvalues at rounding level of zero count as equal.
        out[f"{prefix}_degenerate"] = gap <= max(DEGENERATE_REL * max(abs(w[k]), abs(w[other])),
                                                 RANK_REL * max_eig)
    return out


def check_axis(prefix: str, r, m: dict, pid: str, bad, max_rel: dict) -> None:
    """Compares one stored ellipsoid axis (eigenvector, t, sign-free t) with the recomputation."""
    col = f"{prefix}_eigenvector"
    v = np.asarray(r[col], dtype=np.float64)
    if v.shape != (6,):
        bad(col, f"{pid}: {col} has {v.size} values, not 6")
        return
    if abs(np.linalg.norm(v) - 1.0) > 1e-9:
        bad(col, f"{pid}: {col} not unit (|v| = {np.linalg.norm(v)!r})")
    vr = sign_rule(v)
    if not np.array_equal(vr, v):
        bad(f"{prefix}_sign_rule", f"{pid}: stored {col} breaks the sign rule "
            f"(largest-|.| component negative): {v.tolist()}")
    tol_v = max(REL, 1e-13 * m["max_eig"] / max(m[f"{prefix}_gap"], 1e-300))
    dv = float(np.abs(vr - m[col]).max())
    max_rel[col] = max(max_rel.get(col, 0.0), dv)
    if dv > tol_v:
        bad(col, f"{pid}: {col} stored {v.tolist()}, recomputed {m[col].tolist()} "
            f"(max |diff| {dv:.3e})")
    for k in (f"{prefix}_t", f"{prefix}_t_sign_free"):
        s = float(r[k])
        if not close(s, m[k], max(REL, tol_v), max(ABS, tol_v)):
            bad(k, f"{pid}: {k} stored {s!r}, recomputed {m[k]!r}")


def table_files(out: Path, table: str) -> list[Path]:
    """The table's Parquet files, sorted: `object=<id>/part-0.parquet` per object, or, in a
    compacted dataset, `part-<k>.parquet` and `object-<id>.parquet` (names starting with `.` or
    `_` are skipped, as readers skip them)."""
    base = out / table
    return sorted(f for f in base.rglob("*.parquet")
                  if not any(p.startswith((".", "_")) for p in f.relative_to(base).parts))


def read_table_files(out: Path, table: str):
    """Yields (object partition or file name, pyarrow Table) per file, files sorted, rows in
    file order."""
    for f in table_files(out, table):
        name = f.parent.name if f.parent != out / table else f.stem
        yield name.split("=", 1)[-1], pq.read_table(f, partitioning=None)


def check_normalisation(out: Path, normalised: list, bad) -> None:
    """The dataset-wide normalisation (dataset.json) against the recomputed metrics: the maxima,
    and each pair's q_force_closure = 1 - fc/max fc, q_dexterity = sigma_min over the largest
    sigma_max (eq. 12) or the largest sigma_min, q_torque = t and the weighted score."""
    record = out / "dataset.json"
    if not record.exists() or not normalised:
        print("  normalisation: no dataset.json, not checked")
        return
    import json
    d = json.loads(record.read_text())
    if not d.get("finished"):
        print("  normalisation: unfinished, not checked")
        return
    max_fc = max(n[1] for n in normalised)
    max_smin = max(n[2] for n in normalised)
    max_smax = max(n[3] for n in normalised)
    for key, ref in (("max_fc_residual", max_fc), ("max_sigma_min", max_smin),
                     ("max_sigma_max", max_smax)):
        if key in d and not close(float(d[key]), ref, 1e-6):
            bad("normalisation", f"dataset.json {key} {d[key]!r}, recomputed {ref!r}")
    normaliser = d.get("dexterity_normaliser", "max_sigma_min")
    divisor = {"max_sigma_max": max_smax, "max_sigma_min": max_smin}.get(normaliser)
    if divisor is None:
        bad("normalisation", f"dataset.json names an unknown dexterity_normaliser {normaliser!r}")
        return
    w = d["weights"]
    for pid, fc, smin, _, t, q in normalised:
        if not q:
            continue
        want = {"q_force_closure": 1.0 - fc / max_fc if max_fc > 0 else 0.0,
                "q_dexterity": smin / divisor if divisor > 0 else 0.0, "q_torque": t}
        want["score"] = (w["alpha"] * want["q_force_closure"] + w["beta"] * want["q_dexterity"]
                         + w["gamma"] * want["q_torque"])
        for k, v in want.items():
            if k in q and not close(float(q[k]), v, 1e-6, 1e-9):
                bad("normalisation", f"{pid}: {k} stored {q[k]!r}, recomputed {v!r} "
                    f"({normaliser})")
    print(f"  normalisation: {len(normalised)} pairs, q_dexterity by {normaliser}")


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(argv[1])
    if not (out / "pairs").is_dir() or not table_files(out, "pairs"):
        print("no pairs table: skipped")
        return 0

    # Contacts per grasp, in contacts-table row order.
    pos, nrm = defaultdict(list), defaultdict(list)
    for _, t in read_table_files(out, "contacts"):
        g = t.column("grasp_id").to_pylist()
        p = np.asarray(t.column("position_m").to_pylist(), dtype=np.float64).reshape(-1, 3)
        n = np.asarray(t.column("normal_inward").to_pylist(), dtype=np.float64).reshape(-1, 3)
        for i, gid in enumerate(g):
            pos[gid].append(p[i])
            nrm[gid].append(n[i])
    pos = {k: np.array(v).reshape(-1, 3) for k, v in pos.items()}
    nrm = {k: np.array(v).reshape(-1, 3) for k, v in nrm.items()}
    empty = np.zeros((0, 3))

    failures: list[str] = []
    per_metric_bad: dict[str, int] = defaultdict(int)
    n_pairs = n_rank_deficient = 0
    normalised: list = []
    n_degenerate = {"torque": 0, "torque_minor": 0}
    max_rel = defaultdict(float)

    def bad(metric: str, msg: str) -> None:
        per_metric_bad[metric] += 1
        if per_metric_bad[metric] <= 5:
            failures.append(msg)

    for part, t in read_table_files(out, "pairs"):
        missing = [c for c in PAIR_COLS if c not in t.column_names]
        if missing:
            failures.append(f"pairs/object={part}: missing columns {missing}")
            per_metric_bad["schema"] += 1
            continue
        rows = t.select(PAIR_COLS).to_pylist()
        qcols = [c for c in NORMALISED_COLS if c in t.column_names]
        stored_q = t.select(qcols).to_pylist() if qcols else [{} for _ in rows]
        for r, q in zip(rows, stored_q):
            n_pairs += 1
            pid = r["pair_id"]
            rg, lg = r["right_grasp_id"], r["left_grasp_id"]
            # A grasp without contacts has no rows (its ids are checked by check_tables).
            Pr, Pl = pos.get(rg, empty), pos.get(lg, empty)
            Nr, Nl = nrm.get(rg, empty), nrm.get(lg, empty)
            P, C = np.vstack([Pr, Pl]), np.vstack([Nr, Nl])
            if r["contacts_right"] != len(Pr) or r["contacts_left"] != len(Pl):
                bad("contact_counts", f"{pid}: contacts_right/left {r['contacts_right']}/"
                    f"{r['contacts_left']}, contacts table has {len(Pr)}/{len(Pl)}")
            for col, ref in (("contact_positions_m", P), ("contact_normals_inward", C)):
                stored = np.asarray(r[col], dtype=np.float64)
                if stored.shape != (ref.size,):
                    bad(col, f"{pid}: {col} has {stored.size} values, contacts table gives "
                        f"{ref.size} (3 x {len(ref)})")
                elif not np.array_equal(stored, ref.reshape(-1)):
                    d = np.abs(stored - ref.reshape(-1)).max()
                    bad(col, f"{pid}: {col} differs from the contacts table (max |diff| {d:.3e})")

            m = metrics(P, C)
            if m["sigma_min"] == 0.0:
                n_rank_deficient += 1
            for k in ("fc_residual", "fc_residual_sq", "ggt_min_eigenvalue"):
                s = float(r[k])
                if not close(s, m[k]):
                    bad(k, f"{pid}: {k} stored {s!r}, recomputed {m[k]!r}")
                max_rel[k] = max(max_rel[k], abs(s - m[k]) / max(abs(m[k]), ABS))
            # Decisions at a threshold: accept either answer within rounding of the threshold.
            if bool(r["force_closure_ok"]) != m["force_closure_ok"] and \
                    not close(m["ggt_min_eigenvalue"], EPS_FC):
                bad("force_closure_ok", f"{pid}: force_closure_ok stored {r['force_closure_ok']},"
                    f" recomputed {m['force_closure_ok']} (min eig {m['ggt_min_eigenvalue']:.6e})")
            s = float(r["sigma_min"])
            near_rank_cut = close(m["ggt_min_eigenvalue"], RANK_REL * m["max_eig"], 1e-6, 1e-300)
            alt = float(np.sqrt(max(0.0, m["ggt_min_eigenvalue"])))
            if not (close(s, m["sigma_min"]) or (near_rank_cut and (s == 0.0 or close(s, alt)))):
                bad("sigma_min", f"{pid}: sigma_min stored {s!r}, recomputed {m['sigma_min']!r}"
                    f" (min eig {m['ggt_min_eigenvalue']:.3e}, max eig {m['max_eig']:.3e})")

            s = float(r["inv_sigma_max"])
            if not close(s, m["inv_sigma_max"]):
                bad("inv_sigma_max", f"{pid}: inv_sigma_max stored {s!r}, recomputed "
                    f"{m['inv_sigma_max']!r}")
            sigma_max = 1.0 / m["inv_sigma_max"] if m["inv_sigma_max"] > 0 else 0.0
            normalised.append((pid, m["fc_residual"], m["sigma_min"], sigma_max,
                               float(r["torque_t"]), q))
            for prefix in ("torque", "torque_minor"):
                if m[f"{prefix}_degenerate"]:
                    n_degenerate[prefix] += 1
                    continue
                check_axis(prefix, r, m, pid, bad, max_rel)

    check_normalisation(out, normalised, bad)
    print(f"check_metrics: {out}: {n_pairs} pairs recomputed from the contacts table")
    print(f"  degenerate eigenspace (eigenvector/torque comparison skipped): "
          f"major axis {n_degenerate['torque']}, minor axis {n_degenerate['torque_minor']}")
    print(f"  rank-deficient G (sigma_min = 0): {n_rank_deficient}")
    for k, v in sorted(max_rel.items()):
        print(f"  max {'abs' if k.endswith('eigenvector') else 'rel'} deviation {k}: {v:.2e}")
    if per_metric_bad:
        total = sum(per_metric_bad.values())
        print(f"check_metrics: {total} mismatch(es): "
              + ", ".join(f"{k} {v}" for k, v in sorted(per_metric_bad.items())), file=sys.stderr)
        for f in failures:
            print(f"  - {f}", file=sys.stderr)
        return 1
    print("check_metrics: OK")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
