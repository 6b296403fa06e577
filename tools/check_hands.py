#!/usr/bin/env python3
"""Check the hand assets with a small numpy FK (tools/urdf_fk.py) and derive the palm frames.

  python3 tools/check_hands.py            # from the repository root; needs ../shared for Allegro
                                          # and for the RH8D kinematics comparison

For every profile side it:
  * derives approach_axis (outward normal of the palm face the fingers curl toward),
    palm_origin (centre of that face; across-the-hand coordinate at the mean finger base) and
    finger_axis (mean wrist->tip direction of the open non-thumb fingers, made perpendicular to
    the approach axis) and compares them with the profile;
  * checks that at q=0 the fingers point along finger_axis, that increasing every closing joint
    moves the fingertip toward the palm side (thumb: toward the middle fingertip);
  * reports the worst overlap between links of different fingers at the open pose and at every
    C-shape preshape, and the left/right mirror agreement;
  * for RH8D: joint-by-joint identity of the kinematics with shared/hands/rh8d and no meshes.
Exits non-zero on a failed check.
"""
import os
import sys
import tomllib
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from urdf_fk import Urdf, Shape, sample_shape, inside_depth  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(REPO, "..", "shared")
HANDS = {
    "rh8d": (os.path.join(REPO, "assets/hands/rh8d"), os.path.join(REPO, "assets/hands/rh8d/profile.toml")),
    "allegro": (os.path.join(SHARED, "hands/allegro"), os.path.join(REPO, "assets/hands/allegro/profile.toml")),
}
FAIL = []


def check(ok, msg):
    print(("  ok   " if ok else "  FAIL ") + msg)
    if not ok:
        FAIL.append(msg)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(unit(a) @ unit(b), -1, 1)))


def shapes(u, link):
    out = []
    for s in u.shapes.get(link, []):
        if s.kind == "mesh":  # Allegro fingertip OBJ: bounded by a 12 mm sphere
            out.append(Shape("sphere", s.T, radius=0.012))
        else:
            out.append(s)
    return out


def pose(u, prof, pre):
    q = dict(prof.get("fixed_joints", {}))
    for f in prof["fingers"]:
        signs = f.get("closing_sign", [1.0] * len(f["joints"]))
        for j, s in zip(f["joints"], signs):
            jj = u.jmap[j]
            q[j] = float(np.clip(s * pre, jj.lower, jj.upper))
    return q


def finger_groups(u, palm):
    """link -> finger id (the first link below the palm on its chain)."""
    g = {}
    for j in u.joints:
        if j.parent == palm:
            for l in u.subtree(j.child):
                if u.shapes.get(l):
                    g[l] = j.child
    return g


def tip_of(u, prof, f):
    """The most distal link of a finger (end of its first joint's subtree chain)."""
    l = u.jmap[f["joints"][-1]].child
    while True:
        kids = [j.child for j in u.joints if j.parent == l]
        if not kids:
            return l
        l = kids[0]


def derive(u, prof):
    palm = prof["palm_link"]
    fingers = [f for f in prof["fingers"] if f["name"] != "thumb"]
    T0 = u.fk(pose(u, prof, 0.0), root=palm)
    vel = np.zeros(3)
    dirs, bases = [], []
    for f in fingers:
        tip = tip_of(u, prof, f)
        base = u.jmap[f["joints"][0]]
        b = T0[base.child][:3, 3]
        if base.parent != palm:
            b = T0[base.parent][:3, 3]
        bases.append(b)
        dirs.append(unit(T0[tip][:3, 3] - b))
        q = pose(u, prof, 0.0)
        q[f["joints"][0]] += 0.05
        vel += u.fk(q, root=palm)[tip][:3, 3] - T0[tip][:3, 3]
    # palm faces: boxes of the palm link
    best = None
    for s in shapes(u, palm):
        if s.kind != "box":
            continue
        for ax in range(3):
            for sg in (-1, 1):
                n = s.T[:3, ax] * sg
                c = s.T[:3, 3] + n * s.p["size"][ax] / 2
                area = np.prod(np.delete(s.p["size"], ax))
                score = n @ unit(vel)
                if best is None or score > best[0] + 1e-9:
                    best = (score, n, [(c, area)])
                elif abs(score - best[0]) < 1e-9:
                    best[2].append((c, area))
    _, approach, faces = best
    origin = sum(c * a for c, a in faces) / sum(a for _, a in faces)
    fdir = np.mean(dirs, 0)
    fdir = unit(fdir - (fdir @ approach) * approach)
    width = np.cross(approach, fdir)
    # across the hand: midway between the outermost non-thumb finger roots (all palm children
    # except the thumb's chain, so the RH8D little finger counts)
    thumb = next(f for f in prof["fingers"] if f["name"] == "thumb")
    roots = []
    for j in u.joints:
        if j.parent == palm and j.type != "fixed" and thumb["joints"][0] not in [
                jj.name for jj in u.joints if jj.parent in u.subtree(j.child)]:
            roots.append(T0[j.child][:3, 3] @ width)
    origin = origin + ((min(roots) + max(roots)) / 2 - origin @ width) * width
    return approach, fdir, origin, dirs, T0


def check_side(hand, side, hdir, prof, top):
    print(f"[{hand} {side}]")
    u = Urdf(os.path.join(hdir, prof["urdf"]))
    palm = prof["palm_link"]
    for j in list(prof.get("fixed_joints", {})) + [j for f in prof["fingers"] for j in f["joints"]]:
        check(j in u.jmap, f"joint {j} exists")
    for l in prof["contact_links"]:
        check(l in u.shapes and len(u.shapes[l]) > 0, f"contact link {l} has collision geometry")
    acts = set(u.actuated())
    listed = set(prof.get("fixed_joints", {})) | {j for f in prof["fingers"] for j in f["joints"]}
    check(acts == listed, f"every actuated joint is fixed or in a finger (missing {sorted(acts - listed)})")
    for j, v in prof.get("fixed_joints", {}).items():
        jj = u.jmap[j]
        check(jj.lower <= v <= jj.upper, f"fixed {j} = {v} within [{jj.lower}, {jj.upper}]")

    ap, fa, po, dirs, T0 = derive(u, prof)
    np.set_printoptions(precision=4, suppress=True)
    print(f"  derived approach {ap}, finger {fa}, palm_origin {po}")
    A, F, P = unit(prof["approach_axis"]), unit(prof["finger_axis"]), np.array(prof["palm_origin"])
    check(abs(A @ F) < 1e-6, "approach_axis perpendicular to finger_axis")
    check(angle_deg(A, ap) < 2, f"approach_axis within 2 deg of derived ({angle_deg(A, ap):.2f})")
    check(angle_deg(F, fa) < 2, f"finger_axis within 2 deg of derived ({angle_deg(F, fa):.2f})")
    check(np.linalg.norm(P - po) < 0.003, f"palm_origin within 3 mm of derived ({1000 * np.linalg.norm(P - po):.2f} mm)")
    print(f"  width axis (approach x finger) = {np.cross(A, F)}")
    for f, d in zip([f for f in prof["fingers"] if f["name"] != "thumb"], dirs):
        a = angle_deg(d, F)
        check(a < 20, f"q=0 {f['name']} base->tip along finger_axis ({a:.1f} deg, tilted {np.degrees(np.arcsin(d @ A)):.1f} toward palm)")

    # thumb opposition: tip distance to the index/middle tips at the two most closed preshapes
    thumb = next(f for f in prof["fingers"] if f["name"] == "thumb")
    idx = next(f for f in prof["fingers"] if f["name"] == "index")
    mid = next(f for f in prof["fingers"] if f["name"] == "middle")
    tfix = [j for j in prof.get("fixed_joints", {}) if "thumb" in j or j in ("joint_12.0", "joint_13.0")]

    def opp(qfix):
        d = 0.0
        for c in top["c_shapes"][:2]:
            q = pose(u, prof, c["preshape"])
            q.update(qfix)
            T = u.fk(q, root=palm)
            m = (T[tip_of(u, prof, mid)][:3, 3] + T[tip_of(u, prof, idx)][:3, 3]) / 2
            d += np.linalg.norm(T[tip_of(u, prof, thumb)][:3, 3] - m)
        return d / 2

    if tfix:
        cur = {j: prof["fixed_joints"][j] for j in tfix}
        grids = [np.linspace(u.jmap[j].lower, u.jmap[j].upper, 12) for j in tfix]
        best = min((opp(dict(zip(tfix, v))), tuple(np.round(v, 2))) for v in np.array(np.meshgrid(*grids)).reshape(len(tfix), -1).T)
        print(f"  thumb opposition: {tfix} = {list(cur.values())} -> mean tip gap {1000 * opp(cur):.1f} mm; grid best {best[1]} -> {1000 * best[0]:.1f} mm")
    T = u.fk(pose(u, prof, top["c_shapes"][0]["preshape"]), root=palm)
    h = (T[tip_of(u, prof, thumb)][:3, 3] - P) @ A
    check(h > 0.03, f"thumb opposed: its tip {1000 * h:.0f} mm in front of the palm at the most closed preshape")

    # closing direction
    for pre in sorted({0.0} | {c["preshape"] for c in top["c_shapes"]}):
        q0 = pose(u, prof, pre)
        T = u.fk(q0, root=palm)
        for f in prof["fingers"]:
            tip = tip_of(u, prof, f)
            signs = f.get("closing_sign", [1.0] * len(f["joints"]))
            for j, s in zip(f["joints"], signs):
                q = dict(q0)
                q[j] += 0.05 * s
                T1 = u.fk(q, root=palm)
                if f["name"] == "thumb":
                    mt = T[tip_of(u, prof, mid)][:3, 3]
                    ok = np.linalg.norm(T1[tip][:3, 3] - mt) < np.linalg.norm(T[tip][:3, 3] - mt)
                    what = "thumb tip nearer the middle tip"
                else:
                    # the tip rotates toward the palm side: its velocity has a component along
                    # approach x joint-axis sense consistent with curling (dir x vel . width)
                    jt = u.jmap[j]
                    w = T[jt.child][:3, :3] @ unit(jt.axis) * s
                    d = T[tip][:3, 3] - T[jt.child][:3, 3]
                    v = np.cross(w, d)
                    ok = v @ A > 0 if pre == 0.0 else (np.cross(d, v) @ np.cross(F, A)) > 0
                    what = "tip moves toward the palm side" if pre == 0.0 else "curls the same way"
                if pre in (0.0, top["c_shapes"][0]["preshape"]):
                    check(ok, f"pre {pre}: +{s:g}*{j} -> {what}")
                elif not ok:
                    check(ok, f"pre {pre}: +{s:g}*{j} -> {what}")

    # overlaps between fingers
    groups = finger_groups(u, palm)
    rng = np.random.default_rng(1)
    for pre in [0.0] + [c["preshape"] for c in top["c_shapes"]]:
        T = u.fk(pose(u, prof, pre), root=palm)
        worst = (0.0, None)
        links = [l for l in groups]
        pts = {}
        for l in links:
            P = np.vstack([sample_shape(s, 600, rng) for s in shapes(u, l)])
            pts[l] = P @ T[l][:3, :3].T + T[l][:3, 3]
        for a in links:
            for b in links:
                if groups[a] == groups[b]:
                    continue
                Tb = np.linalg.inv(T[b])
                Pb = pts[a] @ Tb[:3, :3].T + Tb[:3, 3]
                d = max(inside_depth(s, Pb).max() for s in shapes(u, b))
                if d > worst[0]:
                    worst = (d, (a, b))
        check(worst[0] < 0.002, f"pre {pre}: worst overlap between fingers {1000 * worst[0]:.2f} mm {worst[1] or ''}")
        # fingertips vs palm
        pshapes = shapes(u, palm)
        dp = 0.0
        for l in links:
            if u.jmap and any(j.child == l and j.parent == palm for j in u.joints):
                continue  # proximal links sit on the palm
            par = [j.parent for j in u.joints if j.child == l][0]
            if par == palm:
                continue
            P = pts[l]
            dp = max(dp, max(inside_depth(s, P).max() for s in pshapes))
        print(f"  info pre {pre}: deepest non-proximal finger link into the palm {1000 * dp:.2f} mm")
    return u


def mirror_check(hand, top, hdirs):
    print(f"[{hand} left vs right mirror]")
    ur = Urdf(os.path.join(hdirs, top["right"]["urdf"]))
    ul = Urdf(os.path.join(hdirs, top["left"]["urdf"]))
    pr, pl = top["right"], top["left"]
    # mirror plane: perpendicular to the width axis
    w = np.cross(unit(pr["approach_axis"]), unit(pr["finger_axis"]))
    M = np.eye(3) - 2 * np.outer(w, w)
    for c in top["c_shapes"]:
        Tr = ur.fk(pose(ur, pr, c["preshape"]), root=pr["palm_link"])
        Tl = ul.fk(pose(ul, pl, c["preshape"]), root=pl["palm_link"])
        err = 0.0
        for fr, fl in zip(pr["fingers"], pl["fingers"]):
            assert fr["name"] == fl["name"]
            tr, tl = tip_of(ur, pr, fr), tip_of(ul, pl, fl)
            e = np.linalg.norm(M @ Tr[tr][:3, 3] - Tl[tl][:3, 3])
            err = max(err, e)
            if e > 0.003:
                print(f"  info pre {c['preshape']}: {fr['name']} tip mirror error {1000 * e:.1f} mm")
        check(err < 0.015, f"pre {c['preshape']}: left tips mirror the right ones by finger name (max {1000 * err:.2f} mm)")


def rh8d_identity():
    print("[rh8d kinematics vs shared]")
    for side in ("right", "left"):
        ref = os.path.join(SHARED, "hands/rh8d", f"rh8d_{side}.urdf")
        ours = os.path.join(REPO, "assets/hands/rh8d", f"rh8d_{side}.urdf")
        text = open(ours).read()
        check("<mesh" not in text and "package://" not in text, f"{side}: no mesh references")
        if not os.path.exists(ref):
            print("  skip: ../shared absent")
            continue
        a, b = Urdf(ref), Urdf(ours)
        check([l for l in a.links] == [l for l in b.links], f"{side}: same links")
        same = True
        for ja, jb in zip(a.joints, b.joints):
            for k in ("name", "type", "parent", "child", "lower", "upper", "mimic"):
                same &= getattr(ja, k) == getattr(jb, k)
            same &= np.array_equal(ja.xyz, jb.xyz) and np.array_equal(ja.rpy, jb.rpy) and np.array_equal(ja.axis, jb.axis)
        check(same and len(a.joints) == len(b.joints), f"{side}: joints identical (names, types, origins, axes, limits, mimic)")
        kinds = {s.kind for l in b.shapes.values() for s in l}
        check(kinds <= {"box", "cylinder", "sphere", "capsule"}, f"{side}: primitive collisions only {sorted(kinds)}")


def main():
    rh8d_identity()
    for hand, (hdir, ppath) in HANDS.items():
        if not os.path.isdir(hdir):
            print(f"skip {hand}: {hdir} absent")
            continue
        top = tomllib.load(open(ppath, "rb"))
        for side in ("right", "left"):
            check_side(hand, side, hdir, top[side], top)
        mirror_check(hand, top, hdir)
    print("FAILED:" if FAIL else "all checks passed", *FAIL, sep="\n  ")
    sys.exit(1 if FAIL else 0)


if __name__ == "__main__":
    main()
