#!/usr/bin/env python3
"""Self-test of check_metrics.py / check_tables.py on a synthetic `pairs` table.

Usage: selftest_metrics.py OUT_DIR

Copies OUT_DIR's objects/grasps/contacts/enclosed_points tables and manifest into a temporary
directory, adds a few low-contact grasps (1 or 0 contacts, copied from real rows) to exercise
rank-deficient and degenerate cases, and writes a `pairs` table whose expected metrics come
from code independent of check_metrics.py: an explicit SVD of G and cross products for G c.
It then asserts that both checkers accept the clean table and that check_metrics rejects
corrupted copies. The temporary data is deleted afterwards.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

HERE = Path(__file__).resolve().parent
TABLES = ["objects", "grasps", "contacts", "enclosed_points"]


def expected(P: np.ndarray, C: np.ndarray) -> dict:
    """Metrics via SVD of G (6 x 3N, built by columns) and explicit cross products."""
    n = len(P)
    cols = []
    for p in P:
        for e in np.eye(3):
            cols.append(np.concatenate([e, np.cross(p, e)]))
    G = np.array(cols).T if cols else np.zeros((6, 0))
    f = C.sum(axis=0) if n else np.zeros(3)
    tau = np.cross(P, C).sum(axis=0) if n else np.zeros(3)
    fc = float(np.sqrt(f @ f + tau @ tau))
    U, s, _ = np.linalg.svd(G, full_matrices=True) if n else (np.eye(6), np.zeros(0), None)
    sv = np.zeros(6)
    sv[: len(s)] = s  # missing singular values of a wide-short G are zero
    order = np.argsort(sv)  # ascending; U columns follow sv
    ev = sv[order] ** 2
    min_eig, max_eig = float(ev[0]), float(ev[-1])
    out = dict(fc_residual=fc, fc_residual_sq=fc * fc, ggt_min_eigenvalue=min_eig,
               force_closure_ok=bool(min_eig >= 0.01),
               sigma_min=0.0 if min_eig <= 1e-12 * max_eig else float(sv[order[0]]),
               inv_sigma_max=1.0 / float(sv[order[-1]]) if max_eig > 0 else 0.0)
    for prefix, k in (("torque", order[-1]), ("torque_minor", order[0])):
        v = U[:, k].copy()
        a = np.abs(v)
        for j in range(6):  # first component within 1e-9 of the largest |.|
            if a[j] >= a.max() - 1e-9:
                break
        if v[j] < 0:
            v = -v
        nf = float(np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2))
        t, tsf = (0.5, 0.0) if nf < 1e-12 else (0.5 + 0.5 * v[2] / nf, abs(v[2]) / nf)
        out[f"{prefix}_eigenvector"] = v
        out[f"{prefix}_t"], out[f"{prefix}_t_sign_free"] = float(t), float(tsf)
    return out


def replace(t: pa.Table, name: str, values) -> pa.Table:
    """Replaces one column, keeping its field (type and nullability)."""
    i = t.schema.get_field_index(name)
    return t.set_column(i, t.schema.field(i), pa.array(values, t.schema.field(i).type))


def run(script: str, d: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(HERE / script), str(d)], capture_output=True,
                          text=True)


def main(argv: list[str]) -> int:
    src = Path(argv[1])
    tmp = Path(tempfile.mkdtemp(prefix="bimanus-selftest-"))
    try:
        return _main(src, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _main(src: Path, tmp: Path) -> int:
    d = tmp / "out"
    d.mkdir()
    for t in TABLES + ["_complete"]:
        shutil.copytree(src / t, d / t)
    shutil.copy(src / "manifest.json", d / "manifest.json")

    obj_dirs = sorted(p for p in (d / "grasps").iterdir() if p.is_dir())
    schema = pa.schema([
        ("pair_id", pa.string()), ("object_id", pa.string()),
        ("right_grasp_id", pa.string()), ("left_grasp_id", pa.string()),
        ("palm_distance_m", pa.float32()),
        ("contacts_right", pa.uint32()), ("contacts_left", pa.uint32()),
        ("fc_residual", pa.float64()), ("fc_residual_sq", pa.float64()),
        ("ggt_min_eigenvalue", pa.float64()), ("force_closure_ok", pa.bool_()),
        ("sigma_min", pa.float64()),
        ("torque_eigenvector", pa.list_(pa.float64(), 6)),
        ("torque_t", pa.float64()), ("torque_t_sign_free", pa.float64()),
        ("torque_minor_eigenvector", pa.list_(pa.float64(), 6)),
        ("torque_minor_t", pa.float64()), ("torque_minor_t_sign_free", pa.float64()),
        ("inv_sigma_max", pa.float64()),
        ("contact_positions_m", pa.list_(pa.float64())),
        ("contact_normals_inward", pa.list_(pa.float64())),
    ])
    total = 0
    for k, od in enumerate(obj_dirs):
        oid = od.name.split("=", 1)[1]
        gpath, cpath = od / "part-0.parquet", d / "contacts" / od.name / "part-0.parquet"
        g, c = pq.read_table(gpath), pq.read_table(cpath)
        if k == 0 and g.num_rows:
            # Low-contact grasps: one right with 1 contact, one left with 1, one left with 0.
            extra_g, extra_c = [], []
            for side, ncont, suffix in (("right", 1, "R9001"), ("left", 1, "L9001"),
                                        ("left", 0, "L9000")):
                rows = g.filter(pc.equal(g["side"], side))
                if not rows.num_rows:
                    continue
                row = rows.slice(0, 1)
                gid = f"{oid}/{suffix}"
                row = replace(row, "grasp_id", [gid])
                row = replace(row, "contact_count", [ncont])
                row = replace(row, "enclosed_count", [0])
                extra_g.append(row)
                cr = c.filter(pc.equal(c["grasp_id"], rows["grasp_id"][0])).slice(0, ncont)
                cr = replace(cr, "grasp_id", [gid] * cr.num_rows)
                extra_c.append(cr)
            g = pa.concat_tables([g] + extra_g)
            c = pa.concat_tables([c] + extra_c)
            pq.write_table(g, gpath)
            pq.write_table(c, cpath)
            o = pq.read_table(d / "objects" / od.name / "part-0.parquet")
            for side in ("right", "left"):
                col = f"grasps_{side}"
                n = int(pc.sum(pc.equal(g["side"], side)).as_py())
                o = replace(o, col, [n])
            pq.write_table(o, d / "objects" / od.name / "part-0.parquet")

        gid_list = g["grasp_id"].to_pylist()
        sides = g["side"].to_pylist()
        palm = dict(zip(gid_list, np.asarray(g["palm_position_m"].to_pylist(), np.float32)))
        cg = c["grasp_id"].to_pylist()
        cp = np.asarray(c["position_m"].to_pylist(), np.float64).reshape(-1, 3)
        cn = np.asarray(c["normal_inward"].to_pylist(), np.float64).reshape(-1, 3)
        rights = [x for x, s in zip(gid_list, sides) if s == "right"]
        lefts = [x for x, s in zip(gid_list, sides) if s == "left"]
        # Every pair of the low-contact grasps plus a sample of real pairs.
        pairs = [(r, l) for r in rights for l in lefts]
        rng = np.random.default_rng(k)
        keep = [p for p in pairs if "/R9" in p[0] or "/L9" in p[1]]
        real = [p for p in pairs if p not in keep]
        keep += [real[i] for i in rng.choice(len(real), min(60, len(real)), replace=False)]
        cols = {f.name: [] for f in schema}
        for i, (r, l) in enumerate(keep):
            mr = [j for j, x in enumerate(cg) if x == r]
            ml = [j for j, x in enumerate(cg) if x == l]
            P, C = cp[mr + ml], cn[mr + ml]
            e = expected(P, C)
            cols["pair_id"].append(f"{oid}/P{i:05d}")
            cols["object_id"].append(oid)
            cols["right_grasp_id"].append(r)
            cols["left_grasp_id"].append(l)
            cols["palm_distance_m"].append(float(np.linalg.norm(palm[r] - palm[l])))
            cols["contacts_right"].append(len(mr))
            cols["contacts_left"].append(len(ml))
            for key in ("fc_residual", "fc_residual_sq", "ggt_min_eigenvalue",
                        "force_closure_ok", "sigma_min", "torque_t", "torque_t_sign_free",
                        "torque_minor_t", "torque_minor_t_sign_free", "inv_sigma_max"):
                cols[key].append(e[key])
            for key in ("torque_eigenvector", "torque_minor_eigenvector"):
                cols[key].append(e[key].tolist())
            cols["contact_positions_m"].append(P.reshape(-1).tolist())
            cols["contact_normals_inward"].append(C.reshape(-1).tolist())
        (d / "pairs" / od.name).mkdir(parents=True)
        pq.write_table(pa.table(cols, schema=schema), d / "pairs" / od.name / "part-0.parquet")
        total += len(keep)

    ok = True
    for script in ("check_tables.py", "check_metrics.py"):
        res = run(script, d)
        print(f"--- {script} on the clean synthetic pairs table (rc {res.returncode})")
        print(res.stdout.rstrip())
        if res.returncode != 0:
            print(res.stderr.rstrip())
            ok = False

    # Corruptions check_metrics must catch.
    first = sorted((d / "pairs").glob("*/*.parquet"))[0]
    clean = pq.read_table(first)

    def corrupt(name, fn):
        nonlocal ok
        t = fn(clean)
        pq.write_table(t, first)
        res = run("check_metrics.py", d)
        caught = res.returncode != 0
        print(f"--- corruption '{name}': {'caught' if caught else 'NOT CAUGHT'}")
        if not caught:
            ok = False
        pq.write_table(clean, first)

    def tweak(name, f):
        return lambda t: replace(t, name, [f(j, v) for j, v in enumerate(t[name].to_pylist())])

    last = clean.num_rows - 1  # a real (well-conditioned) pair
    corrupt("fc_residual * (1 + 1e-7)", tweak("fc_residual", lambda j, v: v * (1 + 1e-7) if j == last else v))
    corrupt("sigma_min + 1e-6", tweak("sigma_min", lambda j, v: v + 1e-6 if j == last else v))
    corrupt("ggt_min_eigenvalue * 1.001", tweak("ggt_min_eigenvalue", lambda j, v: v * 1.001 if j == last else v))
    corrupt("force_closure_ok flipped", tweak("force_closure_ok", lambda j, v: (not v) if j == last else v))
    corrupt("eigenvector sign flipped", tweak("torque_eigenvector", lambda j, v: [-x for x in v] if j == last else v))
    corrupt("torque_t 1 - t", tweak("torque_t", lambda j, v: 1 - v if j == last and abs(v - 0.5) > 1e-6 else v))
    corrupt("contact position changed", tweak("contact_positions_m", lambda j, v: [v[0] + 1e-9] + v[1:] if j == last else v))
    corrupt("contacts_left off by one", tweak("contacts_left", lambda j, v: v + 1 if j == last else v))
    print(f"selftest: {total} synthetic pairs; {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
