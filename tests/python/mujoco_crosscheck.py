#!/usr/bin/env python3
"""Replays a sample of a bimanus dataset's pairs in MuJoCo and compares the shake verdicts.

Each sampled pair is exported with `bimanus export --pair ID DATASET --format mjcf`, which
writes the MuJoCo scene and its replay protocol (`<scene>.protocol.json`): the same object
hulls, masses, hands, grip model, poses, squeeze, settle, shake phases and their profile,
thresholds and abort rule as bimanus's rapier shake test. This script replays that protocol in
MuJoCo, measures the object's slip in the hands' frame as bimanus does, and writes:

- a JSON summary: confusion table (both pass, both fail, rapier-only, mujoco-only), agreement,
  Pearson correlation of the max translation, CPU time per pair;
- a CSV with one row per pair (pair id, both verdicts, both max translations and rotations);
- the same table printed.

It exits 1 when the agreement is below --min-agreement.

MuJoCo settings (all set in the exported scene's <option> and geoms; see
docs/mujoco-crosscheck.md):
- timestep 0.002 s, integrator implicitfast (implicit in the servo damping);
- cone elliptic, impratio 10, condim 3 (sliding friction only, like rapier), friction
  `shake_test.physics.friction` on every geom (MuJoCo uses the larger of a pair's: the same);
- solref 0.005 1 on every geom (stiffer than MuJoCo's default 0.02 1, at its stable limit of two
  steps); solimp at MuJoCo's default (0.9 0.95 0.001 0.5 2); the mimic joints' equality
  constraints at MuJoCo's defaults;
- fingers: position actuators kp = servo_stiffness, kv = servo_damping, forcerange =
  +-effort_scale * URDF effort (grip "motor"); hand roots are driven bodies: heavy (100 kg),
  gravity-compensated free bodies whose pose and velocity are set before every step (MuJoCo
  gives mocap bodies no velocity, so friction would not carry the object). With grip
  "kinematic" every touching link is a driven body instead. With a compliant wrist
  (`[shake_test.wrist]`) the driven body is the hand's `arm`, and the hand's tree hangs from it
  by three slides and three hinges at the palm frame with bounded position actuators at 0 (the
  protocol lists them with the servos, so the replay needs nothing more).
- every hinge (finger or wrist) has joint damping 0.1 N m s/rad: rapier's multibodies add that
  to each free angular degree of freedom, implicitly, on top of the servo's own;
- hand geoms collide with the object only (contype/conaffinity).

Usage:
  mujoco_crosscheck.py DATASET --bimanus target/release/bimanus [--sample 60]
      [--min-agreement 0.9] [--grip motor|kinematic] [--out-dir DIR]
  mujoco_crosscheck.py DATASET --bimanus target/release/bimanus --trace PAIR trace.csv
"""

import argparse
import csv
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np
import pyarrow.parquet as pq

# --- quaternions (w, x, y, z) and poses (position, quaternion) -----------------------------


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_rotate(q, v):
    return quat_mul(quat_mul(q, np.array([0.0, *v])), quat_conj(q))[1:]


def quat_slerp(a, b, s):
    a, b = np.asarray(a, float), np.asarray(b, float)
    dot = float(np.dot(a, b))
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:
        q = a + s * (b - a)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - s) * theta) * a + math.sin(s * theta) * b) / math.sin(theta)


def pose_mul(a, b):
    return a[0] + quat_rotate(a[1], b[0]), quat_mul(a[1], b[1])


def pose_inv(a):
    qi = quat_conj(a[1])
    return -quat_rotate(qi, a[0]), qi


IDENTITY = (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


def motion_pose(motion, offset):
    """The hands' pose for a shake phase at `offset` (physics::Motion::world_from_hands)."""
    kind, axis = motion.split("_")
    unit = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}[axis]
    if kind == "translate":
        return unit * offset, IDENTITY[1]
    half = 0.5 * offset
    return np.zeros(3), np.array([math.cos(half), *(unit * math.sin(half))])


class Tracker:
    """Running slip maxima of one phase: `reference^-1 * hands^-1 * object` (physics::shake)."""

    def __init__(self, name, reference):
        self.name, self.reference = name, reference
        self.max_translation_m = 0.0
        self.max_rotation_rad = 0.0

    def record(self, world_from_hands, world_from_object):
        delta = pose_mul(pose_inv(self.reference), pose_mul(pose_inv(world_from_hands), world_from_object))
        if np.all(np.isfinite(delta[0])) and np.all(np.isfinite(delta[1])):
            q = delta[1] / np.linalg.norm(delta[1])
            translation = float(np.linalg.norm(delta[0]))
            rotation = 2.0 * math.atan2(float(np.linalg.norm(q[1:])), abs(float(q[0])))
        else:
            translation = rotation = math.inf
        self.max_translation_m = max(self.max_translation_m, translation)
        self.max_rotation_rad = max(self.max_rotation_rad, rotation)
        return translation, rotation


def stop_rule(shake):
    """The slip (translation, rotation) above which a test stops, failed (physics::shake)."""
    if shake.get("stop_at_verdict", False):
        return shake["max_translation_m"], shake["max_rotation_rad"]
    return shake["abort_factor"] * shake["max_translation_m"], math.inf


def motion_profile(name, angle):
    """A shake phase's offset as a share of its amplitude at phase angle `angle` (bimanus's
    `MotionProfile`): `sine` is sin, `smooth` is sin |sin|, at rest at every zero crossing."""
    s = math.sin(angle)
    if name == "sine":
        return s
    if name == "smooth":
        return s * abs(s)
    sys.exit("unknown shake_test.physics.motion_profile %r in the protocol" % name)


def phase_offset(shake, phase, t):
    """The hands' offset (m or rad) at time `t` into `phase` of the protocol's `shake`: a protocol
    written before `motion_profile` existed moved on the sine."""
    angle = 2 * math.pi * phase["frequency_hz"] * t
    return phase["amplitude"] * motion_profile(shake.get("motion_profile", "sine"), angle)


def stops(rule, slip):
    return slip[0] > rule[0] or slip[1] > rule[1]


# --- replay -----------------------------------------------------------------------------------


# The command line's overrides of the exported scene, for experiments (argparse dest names).
SCENE_OVERRIDES = ("timestep", "eq_solref", "solref", "solimp", "impratio", "noslip", "hinge_damping", "torsion")


def overrides_given(args):
    """The scene overrides set on the command line, as `name value` text ("none" if none)."""
    given = []
    for k in SCENE_OVERRIDES:
        v = getattr(args, k, None)
        if v is not None:
            given.append("%s %s" % (k, " ".join(map(str, v)) if isinstance(v, (list, tuple)) else v))
    return ", ".join(given) or "none"


class Replay:
    """One scene and its protocol in MuJoCo."""

    def __init__(self, scene_path, protocol, overrides=None):
        """`overrides`: the command line's scene overrides (see `SCENE_OVERRIDES`), or None."""
        self.p = protocol
        self.model = mujoco.MjModel.from_xml_path(scene_path)
        o = {k: getattr(overrides, k, None) for k in SCENE_OVERRIDES}
        if o["timestep"]:
            self.model.opt.timestep = o["timestep"]
        if o["eq_solref"]:
            self.model.eq_solref[:] = o["eq_solref"]
        if o["solref"]:
            self.model.geom_solref[:] = o["solref"]
        if o["solimp"]:
            self.model.geom_solimp[:, :3] = o["solimp"]
        if o["impratio"]:
            self.model.opt.impratio = o["impratio"]
        if o["noslip"]:
            self.model.opt.noslip_iterations = o["noslip"]
        if o["hinge_damping"] is not None:
            hinge = self.model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
            self.model.dof_damping[self.model.jnt_dofadr[hinge]] = o["hinge_damping"]
        if o["torsion"]:
            self.model.geom_condim[:] = 4
            self.model.geom_friction[:, 1] = o["torsion"]
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("grasp").id)
        self.object = self.model.body(protocol["object_body"]).id
        object_joint = self.model.body_jntadr[self.object]
        self.object_qpos = self.model.jnt_qposadr[object_joint]
        self.object_dof = self.model.jnt_dofadr[object_joint]
        self.ctrl_grasp = np.array([a["grasp"] for a in protocol["actuators"]])
        self.ctrl_squeezed = np.array([a["squeezed"] for a in protocol["actuators"]])
        joints = [self.model.joint(b["joint"]).id for b in protocol["driven"]]
        self.driven = [(self.model.jnt_qposadr[j], self.model.jnt_dofadr[j]) for j in joints]
        pose = lambda r: (np.array(r["pos"], float), np.array(r["quat_wxyz"], float))
        self.driven_grasp = [pose(b["grasp"]) for b in protocol["driven"]]
        self.driven_squeezed = [pose(b["squeezed"]) for b in protocol["driven"]]
        self.current = list(self.driven_grasp)
        self.dt = self.model.opt.timestep
        # How far the driven roots ended a step from where they were driven (m, rad): the most
        # over the test, and this step's (for the trace).
        self.max_lag = [0.0, 0.0]
        self.lag = [0.0, 0.0]
        self.trace = None  # a list of per-step rows when tracing (see `log`)

    def log(self, phase, slip, data=None):
        """Appends this step's row to the trace, with the columns of `bimanus shake --trace`:
        slip, contacts on the object, their normal force, the deepest penetration and the
        object's centre of mass."""
        if self.trace is None:
            return
        d = self.data if data is None else data
        force, normal, deepest, contacts = np.zeros(6), 0.0, 0.0, 0
        for i in range(d.ncon):
            c = d.contact[i]
            if self.object not in (self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]):
                continue
            mujoco.mj_contactForce(self.model, d, i, force)
            contacts += 1
            normal += float(force[0])
            deepest = max(deepest, -float(c.dist))
        x, y, z = (float(v) for v in d.xpos[self.object])
        self.trace.append([phase, float(d.time), slip[0], slip[1], contacts, normal, deepest, x, y, z,
                           self.lag[0], self.lag[1]])

    def world_from_object(self, data=None):
        d = self.data if data is None else data
        return d.xpos[self.object].copy(), d.xquat[self.object].copy()

    def step(self, targets, ctrl, data=None):
        """One step that takes every driven body from its current pose to `targets`: its free
        joint gets the current pose and the velocity that reaches the target in one step
        (linear in the world frame, angular in the body frame, as MuJoCo's free joints use)."""
        d = self.data if data is None else data
        current = self.current if data is None else self.driven_squeezed
        if ctrl.size:
            d.ctrl[:] = ctrl
        for (qa, da), (p0, q0), (p1, q1) in zip(self.driven, current, targets):
            d.qpos[qa:qa + 3] = p0
            d.qpos[qa + 3:qa + 7] = q0
            d.qvel[da:da + 3] = (p1 - p0) / self.dt
            rel = quat_mul(quat_conj(q0), q1)
            rel = rel if rel[0] >= 0 else -rel
            norm = float(np.linalg.norm(rel[1:]))
            angle = 2.0 * math.atan2(norm, float(rel[0]))
            d.qvel[da + 3:da + 6] = rel[1:] / norm * angle / self.dt if norm > 0 else 0.0
        mujoco.mj_step(self.model, d)
        if data is None:
            self.lag = [0.0, 0.0]
            for (qa, _), (p1, q1) in zip(self.driven, targets):
                self.lag[0] = max(self.lag[0], float(np.linalg.norm(d.qpos[qa:qa + 3] - p1)))
                rel = quat_mul(quat_conj(q1), d.qpos[qa + 3:qa + 7])
                self.lag[1] = max(self.lag[1], 2.0 * math.asin(min(1.0, float(np.linalg.norm(rel[1:])))))
            self.max_lag = [max(a, b) for a, b in zip(self.max_lag, self.lag)]
            self.current = list(targets)

    def steps(self, duration_s):
        return int(round(duration_s / self.dt))

    def hold_object(self, qpos):
        """Puts the object back at `qpos` (its free joint's position and quaternion), at rest."""
        d = self.data
        d.qpos[self.object_qpos:self.object_qpos + 7] = qpos
        d.qvel[self.object_dof:self.object_dof + 6] = 0.0

    def squeezed_at(self, a):
        """The actuator targets and driven poses at squeeze fraction `a` (0 grasp, 1 squeezed)."""
        ctrl = self.ctrl_grasp + a * (self.ctrl_squeezed - self.ctrl_grasp)
        poses = [
            (g[0] + a * (q[0] - g[0]), quat_slerp(g[1], q[1], a))
            for g, q in zip(self.driven_grasp, self.driven_squeezed)
        ]
        return poses, ctrl

    def hold_still(self, n, squeeze_at):
        """Steps k = 1..n with the grip at squeeze fraction `squeeze_at(k)` while the object is
        put back at its start pose, at rest and gravity compensated, before every step (as
        bimanus's seat and `hold_through_squeeze` do); then releases it at rest."""
        if n == 0:
            return
        start = self.data.qpos[self.object_qpos:self.object_qpos + 7].copy()
        gravcomp = self.model.body_gravcomp[self.object]
        self.model.body_gravcomp[self.object] = 1.0
        for k in range(1, n + 1):
            self.hold_object(start)
            self.step(*self.squeezed_at(squeeze_at(k)))
            self.log("settle", (0.0, 0.0))
        self.model.body_gravcomp[self.object] = gravcomp
        self.hold_object(start)
        mujoco.mj_forward(self.model, self.data)

    def squeeze_and_settle(self, stop):
        s = self.p["shake"]
        self.hold_still(self.steps(s.get("seat_s", 0.0)), lambda k: 0.0)
        squeeze, settle = self.steps(s["squeeze_s"]), self.steps(s["settle_s"])
        held = squeeze if s.get("hold_through_squeeze", False) else 0
        self.hold_still(held, lambda k: k / max(squeeze, 1))
        tracker = Tracker("settle", IDENTITY)
        for k in range(held + 1, squeeze + settle + 1):
            self.step(*self.squeezed_at(min(k / max(squeeze, 1), 1.0)))
            slip = tracker.record(IDENTITY, self.world_from_object())
            self.log(tracker.name, slip)
            if stops(stop, slip):
                return tracker, True
        return tracker, False

    def shake_phases(self, reference, stop):
        results = []
        for phase in self.p["shake"]["phases"]:
            n = max(self.steps(phase["duration_s"]), 1)
            tracker = Tracker(phase["name"], reference)
            results.append(tracker)
            for k in range(1, n + 1):
                t = phase["duration_s"] * k / n
                offset = phase_offset(self.p["shake"], phase, t)
                hands = motion_pose(phase["motion"], offset)
                self.step([pose_mul(hands, m) for m in self.driven_squeezed], self.ctrl_squeezed)
                slip = tracker.record(hands, self.world_from_object())
                self.log(tracker.name, slip)
                if stops(stop, slip):
                    return results, True
        return results, False

    def gravity_directions(self, reference, stop):
        s = self.p["shake"]
        n = max(self.steps(s["gravity_direction_s"]), 1)
        results = []
        for sign, axis in [(1, 0), (-1, 0), (1, 1), (-1, 1), (1, 2), (-1, 2)]:
            data = mujoco.MjData(self.model)
            mujoco.mj_copyData(data, self.model, self.data)
            gravity = np.zeros(3)
            gravity[axis] = sign * s["gravity_m_s2"]
            self.model.opt.gravity[:] = gravity
            tracker = Tracker("gravity_%s%s" % ("+" if sign > 0 else "-", "xyz"[axis]), reference)
            results.append(tracker)
            aborted = False
            for _ in range(n):
                self.step(self.driven_squeezed, self.ctrl_squeezed, data)
                slip = tracker.record(IDENTITY, self.world_from_object(data))
                self.log(tracker.name, slip, data)
                if stops(stop, slip):
                    aborted = True
                    break
            self.model.opt.gravity[:] = [0, 0, -s["gravity_m_s2"]]
            if aborted:
                return results, True
        return results, False

    def run(self):
        s = self.p["shake"]
        self.model.opt.gravity[:] = [0, 0, -s["gravity_m_s2"]]
        stop = stop_rule(s)
        settle, aborted = self.squeeze_and_settle(stop)
        phases = [settle]
        if not aborted:
            reference = self.world_from_object()
            if s["mode"] == "shake":
                more, aborted = self.shake_phases(reference, stop)
            else:
                more, aborted = self.gravity_directions(reference, stop)
            phases += more
        max_t = max(p.max_translation_m for p in phases)
        max_r = max(p.max_rotation_rad for p in phases)
        passed = (not aborted) and max_t <= s["max_translation_m"] and max_r <= s["max_rotation_rad"]
        return {"passed": passed, "aborted": aborted, "max_translation_m": max_t, "max_rotation_rad": max_r,
                "driven_lag_m": self.max_lag[0], "driven_lag_rad": self.max_lag[1],
                "phases": [(p.name, p.max_translation_m, p.max_rotation_rad) for p in phases]}


# --- dataset, sample, report -----------------------------------------------------------------


def tested_pairs(dataset):
    """(pair_id, rapier passed, rapier max translation) of every shake-tested pair."""
    t = pq.read_table(os.path.join(dataset, "pairs"), columns=["pair_id", "shake_tested"]).to_pylist()
    return [r["pair_id"] for r in t if r["shake_tested"]]


def sample(pair_ids, n):
    """The first `n` pairs by SHA-256 of their id: deterministic, spread over the objects."""
    ranked = sorted(pair_ids, key=lambda p: hashlib.sha256(p.encode()).hexdigest())
    return sorted(ranked if n <= 0 else ranked[:n])


def export(bimanus, dataset, pair_id, scene, grip):
    cmd = [bimanus, "export", "--pair", pair_id, dataset, "--format", "mjcf", "-o", scene]
    if grip:
        cmd += ["--grip", grip]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit("bimanus export failed for %s:\n%s" % (pair_id, done.stderr))
    with open(scene[: -len(".xml")] + ".protocol.json") as f:
        return json.load(f)


def pearson(xs, ys):
    pairs = [(x, y) for x, y in zip(xs, ys) if math.isfinite(x) and math.isfinite(y)]
    if len(pairs) < 2:
        return float("nan")
    a, b = np.array(pairs).T
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def summarise(rows):
    count = lambda r, m: sum(1 for x in rows if x["rapier_pass"] == r and x["mujoco_pass"] == m)
    confusion = {"both_pass": count(True, True), "both_fail": count(False, False),
                 "rapier_only": count(True, False), "mujoco_only": count(False, True)}
    n = len(rows)
    agree = confusion["both_pass"] + confusion["both_fail"]
    cpu = [x["mujoco_cpu_ms"] for x in rows]
    po = agree / n if n else float("nan")
    r_pass = (confusion["both_pass"] + confusion["rapier_only"]) / n if n else float("nan")
    m_pass = (confusion["both_pass"] + confusion["mujoco_only"]) / n if n else float("nan")
    pe = r_pass * m_pass + (1 - r_pass) * (1 - m_pass)
    return {
        "pairs": n,
        "confusion": confusion,
        "agreement": po,
        "kappa": (po - pe) / (1 - pe) if n and pe < 1 else float("nan"),
        "pearson_max_translation": pearson([x["rapier_max_translation_m"] for x in rows],
                                           [x["mujoco_max_translation_m"] for x in rows]),
        "rapier_pass_rate": sum(x["rapier_pass"] for x in rows) / n if n else float("nan"),
        "mujoco_pass_rate": sum(x["mujoco_pass"] for x in rows) / n if n else float("nan"),
        "mujoco_cpu_ms_per_pair_mean": float(np.mean(cpu)) if cpu else float("nan"),
        "mujoco_cpu_ms_per_pair_median": float(np.median(cpu)) if cpu else float("nan"),
        "mujoco_driven_lag_m_max": max((x["mujoco_driven_lag_m"] for x in rows), default=float("nan")),
        "mujoco_driven_lag_rad_max": max((x["mujoco_driven_lag_rad"] for x in rows), default=float("nan")),
    }


def print_table(summary, settings):
    c = summary["confusion"]
    print("MuJoCo %s cross-check (%s): %d pairs" % (mujoco.__version__, settings, summary["pairs"]))
    print("%-18s %12s %12s" % ("", "mujoco pass", "mujoco fail"))
    print("%-18s %12d %12d" % ("rapier pass", c["both_pass"], c["rapier_only"]))
    print("%-18s %12d %12d" % ("rapier fail", c["mujoco_only"], c["both_fail"]))
    print("agreement %.3f, Cohen's kappa %.3f; pass rate rapier %.3f, mujoco %.3f; Pearson r of max translation %.3f"
          % (summary["agreement"], summary["kappa"], summary["rapier_pass_rate"], summary["mujoco_pass_rate"],
             summary["pearson_max_translation"]))
    print("MuJoCo CPU per pair: mean %.1f ms, median %.1f ms"
          % (summary["mujoco_cpu_ms_per_pair_mean"], summary["mujoco_cpu_ms_per_pair_median"]))
    print("driven roots off their paths after a step, at most: %.4f mm, %.2e rad"
          % (1e3 * summary["mujoco_driven_lag_m_max"], summary["mujoco_driven_lag_rad_max"]))


def exported_replay(args, pair_id, scene):
    """The pair exported to `scene` and loaded with the command line's overrides."""
    protocol = export(args.bimanus, args.dataset, pair_id, scene, args.grip)
    return Replay(scene, protocol, args), protocol


def replay_pair(args, pair_id, work, k):
    replay, protocol = exported_replay(args, pair_id, os.path.join(work, "scene_%04d.xml" % k))
    start = time.process_time()
    result = replay.run()
    cpu_ms = 1e3 * (time.process_time() - start)
    b = protocol["bimanus"]
    nan = lambda v: float("nan") if v is None else v
    return {
        "pair_id": pair_id,
        "rapier_pass": bool(b["passed"]),
        "mujoco_pass": bool(result["passed"]),
        "rapier_max_translation_m": nan(b["max_translation_m"]),
        "mujoco_max_translation_m": result["max_translation_m"],
        "rapier_max_rotation_rad": nan(b["max_rotation_rad"]),
        "mujoco_max_rotation_rad": result["max_rotation_rad"],
        "mujoco_aborted": result["aborted"],
        "mujoco_driven_lag_m": result["driven_lag_m"],
        "mujoco_driven_lag_rad": result["driven_lag_rad"],
        "mujoco_cpu_ms": cpu_ms,
        "grip": protocol["grip"]["grip"],
        "wrist": "compliant" if protocol["grip"].get("wrist", {}).get("compliant") else "rigid",
    }


TRACE_COLUMNS = ["phase", "time_s", "slip_m", "slip_rad", "contacts", "normal_force_n", "deepest_penetration_m",
                 "object_x_m", "object_y_m", "object_z_m", "driven_lag_m", "driven_lag_rad"]


def trace_pair(args, pair_id, path):
    """Replays one pair and writes its per-step trace to `path` (the columns of `bimanus shake
    --trace` before the servo errors), so the two engines' steps can be laid side by side."""
    with tempfile.TemporaryDirectory(prefix="bimanus-mjcf-") as work:
        replay, protocol = exported_replay(args, pair_id, os.path.join(work, "scene.xml"))
        replay.trace = []
        result = replay.run()
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(TRACE_COLUMNS)
        w.writerows(replay.trace)
    verdict = lambda passed: "pass" if passed else "fail"
    print("pair %s: MuJoCo %s (max %.1f mm, %.3f rad), rapier %s; wrote %s (%d steps)" % (
        pair_id, verdict(result["passed"]), 1e3 * result["max_translation_m"], result["max_rotation_rad"],
        verdict(protocol["bimanus"]["passed"]), path, len(replay.trace)))
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset", help="a bimanus dataset directory")
    ap.add_argument("--bimanus", default="target/release/bimanus", help="the bimanus binary")
    ap.add_argument("--sample", type=int, default=0, help="pairs to replay (0: every tested pair)")
    ap.add_argument("--min-agreement", type=float, default=0.0,
                    help="exit 1 when the share of agreeing verdicts is below this")
    ap.add_argument("--grip", choices=["motor", "kinematic"], default=None,
                    help="replay with this grip instead of the dataset's recorded one")
    ap.add_argument("--solref", type=float, nargs=2, metavar=("TIMECONST", "DAMPRATIO"),
                    help="override every geom's contact solref (the scene's: 0.005 1)")
    ap.add_argument("--impratio", type=float, help="override the scene's impratio (10)")
    ap.add_argument("--solimp", type=float, nargs=3, metavar=("DMIN", "DMAX", "WIDTH"),
                    help="override every geom's solimp impedance (MuJoCo's default 0.9 0.95 0.001)")
    ap.add_argument("--noslip", type=int, metavar="N",
                    help="override: N noslip iterations (MuJoCo's post-pass that removes friction creep)")
    ap.add_argument("--torsion", type=float, metavar="METRES",
                    help="override: condim 4 with this torsional friction on every geom")
    ap.add_argument("--hinge-damping", type=float, metavar="N_M_S_RAD",
                    help="override every hinge's joint damping (the scene's: 0.1, the damping rapier's "
                         "multibodies add to each free angular degree of freedom)")
    ap.add_argument("--eq-solref", type=float, nargs=2, metavar=("TIMECONST", "DAMPRATIO"),
                    help="override the mimic couplings' solref (MuJoCo's default 0.02 1)")
    ap.add_argument("--timestep", type=float, metavar="SECONDS",
                    help="override the scene's timestep (0.002 s): with a smaller one, the agreement of "
                         "MuJoCo with itself bounds how far two engines can agree")
    ap.add_argument("--out-dir", default="mujoco_crosscheck", help="where the JSON and CSV go")
    ap.add_argument("--trace", nargs=2, metavar=("PAIR", "CSV"),
                    help="replay only this pair and write its per-step trace (as `bimanus shake --trace`)")
    args = ap.parse_args()
    if args.trace:
        return trace_pair(args, *args.trace)

    ids = sample(tested_pairs(args.dataset), args.sample)
    if not ids:
        sys.exit("no shake-tested pairs in %s" % args.dataset)
    os.makedirs(args.out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="bimanus-mjcf-") as work:
        rows = [replay_pair(args, pair_id, work, k) for k, pair_id in enumerate(ids)]
    summary = summarise(rows)
    grips = sorted({r["grip"] for r in rows})
    wrists = sorted({r["wrist"] for r in rows})
    settings = ("grip %s, wrist %s, the scene's timestep 0.002 s, elliptic cone, impratio 10, condim 3, "
                "solref 0.005 1; overrides: %s") % ("/".join(grips), "/".join(wrists), overrides_given(args))
    summary.update({"mujoco_version": mujoco.__version__, "settings": settings, "dataset": args.dataset,
                    "min_agreement": args.min_agreement})
    with open(os.path.join(args.out_dir, "crosscheck.json"), "w") as f:
        json.dump(summary, f, indent=2)
    with open(os.path.join(args.out_dir, "crosscheck_pairs.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    print_table(summary, settings)
    print("wrote %s and %s" % (os.path.join(args.out_dir, "crosscheck.json"),
                               os.path.join(args.out_dir, "crosscheck_pairs.csv")))
    if not summary["agreement"] >= args.min_agreement:
        print("FAIL: agreement %.3f is below --min-agreement %.3f" % (summary["agreement"], args.min_agreement))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
