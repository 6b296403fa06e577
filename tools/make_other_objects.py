#!/usr/bin/env python3
"""Generate a set of objects of another source than the bundled ones and YCB's scans, for
checks that must not be tuned on the data they are judged on (the MuJoCo cross-check, the
solver's self-agreement): closed, outward-wound Wavefront OBJ meshes in metres, verified as
tools/make_objects.py verifies the bundled ones.

  python3 tools/make_other_objects.py --out DIR

  sphere.obj     radius 0.09 m
  bottle.obj     body radius 0.045 m, neck 0.015 m, height 0.28 m
  cone.obj       base radius 0.08 m, height 0.24 m
  vase.obj       a wavy surface of revolution, 0.26 m tall
  torus.obj      ring radius 0.10 m, tube radius 0.035 m
  hex_prism.obj  hexagon of circumradius 0.07 m, 0.26 m long
  l_bracket.obj  an L of 0.26 x 0.20 m arms, 0.06 m thick, 0.07 m deep (not convex)
  star_prism.obj a five-pointed star of radii 0.11 and 0.05 m, 0.08 m thick (not convex)
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_objects import orient, read_obj, revolve, verify, write_obj  # noqa: E402

SEG = 48


def revolved_volume(profile, n=SEG):
    """Volume of the closed (r, h) profile revolved as an n-gon (Pappus on the polygon, with the
    n-gon's area factor)."""
    area_moment = 0.0
    for (r0, h0), (r1, h1) in zip(profile, profile[1:] + profile[:1]):
        # Green's theorem: the integral of r over the enclosed region.
        area_moment += (h1 - h0) * (r0 * r0 + r0 * r1 + r1 * r1) / 6
    return abs(area_moment) * n * math.sin(2 * math.pi / n)


def from_profile(profile, n=SEG):
    v, f = revolve(profile, n)
    return v, f, revolved_volume(profile, n)


def sphere(r=0.09, rings=24):
    prof = [(0.0, -r)] + [
        (r * math.sin(math.pi * i / rings), -r * math.cos(math.pi * i / rings)) for i in range(1, rings)
    ] + [(0.0, r)]
    # revolve() walks the profile as a closed loop; close it along the axis.
    return from_profile(prof)


def bottle():
    prof = [(0.0, 0.0), (0.045, 0.0), (0.045, 0.18), (0.03, 0.22), (0.015, 0.24), (0.015, 0.28), (0.0, 0.28)]
    return from_profile(prof)


def cone(r=0.08, h=0.24):
    return from_profile([(0.0, 0.0), (r, 0.0), (0.0, h)])


def vase(h=0.26, steps=26):
    prof = [(0.0, 0.0)] + [
        (0.05 + 0.02 * math.sin(2.5 * math.pi * i / steps), h * i / steps) for i in range(steps + 1)
    ] + [(0.0, h)]
    return from_profile(prof)


def torus(ring=0.10, tube=0.035, k=24):
    prof = [(ring + tube * math.cos(2 * math.pi * i / k), tube * math.sin(2 * math.pi * i / k)) for i in range(k)]
    v, f = revolve(prof)
    return v, f, revolved_volume(prof)


def hex_prism(r=0.07, length=0.26):
    L = length / 2
    v, f = revolve([(0.0, -L), (r, -L), (r, L), (0.0, L)], n=6)
    return v, f, 1.5 * math.sqrt(3) * r * r * length


def extrude(polygon, centre, depth):
    """A prism over a 2D polygon that every point of sees `centre` (star-shaped about it): each cap is
    a fan about the centre. Returns vertices, triangles (orientation fixed afterwards) and volume."""
    n = len(polygon)
    verts = [(x, y, z) for z in (0.0, depth) for x, y in polygon]
    c0, c1 = len(verts), len(verts) + 1
    verts += [(centre[0], centre[1], 0.0), (centre[0], centre[1], depth)]
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(c0, j, i), (c1, n + i, n + j), (i, j, n + j), (i, n + j, n + i)]
    area = 0.5 * sum(
        polygon[i][0] * polygon[(i + 1) % n][1] - polygon[(i + 1) % n][0] * polygon[i][1] for i in range(n)
    )
    return np.array(verts), np.array(faces), abs(area) * depth


def l_bracket(a=0.26, b=0.20, t=0.06, depth=0.07):
    poly = [(0.0, 0.0), (a, 0.0), (a, t), (t, t), (t, b), (0.0, b)]
    return extrude(poly, (t / 2, t / 2), depth)


def star_prism(outer=0.11, inner=0.05, depth=0.08):
    poly = [
        ((outer if i % 2 == 0 else inner) * math.cos(math.pi * i / 5), (outer if i % 2 == 0 else inner) * math.sin(math.pi * i / 5))
        for i in range(10)
    ]
    return extrude(poly, (0.0, 0.0), depth)


OBJECTS = {
    "sphere": (sphere, "sphere r 0.09 m"),
    "bottle": (bottle, "bottle: body r 0.045 m, neck r 0.015 m, height 0.28 m"),
    "cone": (cone, "cone: base r 0.08 m, height 0.24 m"),
    "vase": (vase, "vase: wavy surface of revolution, 0.26 m tall"),
    "torus": (torus, "torus: ring r 0.10 m, tube r 0.035 m"),
    "hex_prism": (hex_prism, "hexagonal prism: circumradius 0.07 m, length 0.26 m"),
    "l_bracket": (l_bracket, "L bracket: arms 0.26 and 0.20 m, 0.06 m thick, 0.07 m deep"),
    "star_prism": (star_prism, "five-pointed star prism: radii 0.11 and 0.05 m, 0.08 m thick"),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    ok = True
    for name, (fn, note) in OBJECTS.items():
        v, f, vol = fn()
        path = os.path.join(a.out, f"{name}.obj")
        write_obj(path, name, v, orient(v, f), note + " (tools/make_other_objects.py)")
        rv, rf = read_obj(path)
        ok &= verify(f"{name}.obj", rv, rf, vol)
    print("all checks passed" if ok else "CHECK FAILED")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
