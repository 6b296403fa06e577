#!/usr/bin/env python3
"""The MuJoCo replay moves the hands on the protocol's shake profile, as bimanus does.

Usage: check_crosscheck_profile.py DATASET BIMANUS_BINARY

Exports one pair of DATASET (`bimanus export --format mjcf`) and checks:
- the protocol names `shake.motion_profile`, and it is the dataset's recorded one (`sine` for a
  dataset recorded before the key);
- `mujoco_crosscheck.phase_offset`, which the replay's shake phases call, follows it: `smooth`
  is amplitude * sin|sin| (at rest where a phase starts and ends), `sine` amplitude * sin, and a
  protocol without the key (written before it existed) moves on the sine.
Exits 1 on the first failure, naming it.
"""

import json
import math
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mujoco_crosscheck as xc  # noqa: E402


def fail(message):
    print("FAIL: " + message)
    sys.exit(1)


def main():
    dataset, bimanus = sys.argv[1], sys.argv[2]
    pair = xc.sample(xc.tested_pairs(dataset), 1)[0]
    with tempfile.TemporaryDirectory(prefix="bimanus-profile-") as work:
        scene = os.path.join(work, "scene.xml")
        done = subprocess.run([bimanus, "export", "--pair", pair, dataset, "--format", "mjcf", "-o", scene],
                              capture_output=True, text=True)
        if done.returncode != 0:
            fail("bimanus export --pair %s: %s" % (pair, done.stderr.strip()))
        with open(scene[: -len(".xml")] + ".protocol.json") as f:
            shake = json.load(f)["shake"]
    with open(os.path.join(dataset, "manifest.json")) as f:
        # A run recorded before the key moved on the sine, and replays so.
        recorded = json.load(f)["schedule"]["shake_test"]["physics"].get("motion_profile", "sine")
    if shake.get("motion_profile") != recorded:
        fail("pair %s: protocol motion_profile %r, the run recorded %r" % (pair, shake.get("motion_profile"), recorded))
    phase = {"amplitude": 0.02, "frequency_hz": 2.0}
    for k in range(0, 26):
        t = k * 0.01
        s = math.sin(2 * math.pi * 2.0 * t)
        cases = [({"motion_profile": "smooth"}, 0.02 * s * abs(s)), ({"motion_profile": "sine"}, 0.02 * s), ({}, 0.02 * s)]
        for protocol, want in cases:
            got = xc.phase_offset(protocol, phase, t)
            if abs(got - want) > 1e-12:
                fail("phase_offset(%s) at t = %.2f s: %r, want %r" % (protocol, t, got, want))
    # At rest at both ends of a half period: the smooth offset's slope vanishes there.
    h = 1e-6
    for t in (0.0, 0.25):
        slope = (xc.phase_offset({"motion_profile": "smooth"}, phase, t + h)
                 - xc.phase_offset({"motion_profile": "smooth"}, phase, t - h)) / (2 * h)
        if abs(slope) > 1e-4:
            fail("smooth profile moves at %.2f m/s at t = %.2f s" % (slope, t))
    print("pair %s: protocol motion_profile %r; phase_offset follows smooth, sine and the pre-key default" % (pair, recorded))


if __name__ == "__main__":
    main()
