#!/usr/bin/env python3
"""Headless-browser check of a bimanus HTML report (stdlib only).

Usage: check_report.py REPORT_DIR [--screenshot PNG] [--chromium PATH]

Loads REPORT_DIR/index.html in headless Chromium twice: once dumping the DOM after the
scripts ran, once taking a screenshot. Fails (exit 1) when a viewer did not report
data-status="ok", a JavaScript error was recorded or logged, a histogram has no bar of
non-zero height, the gallery is empty, or the featured viewer's canvas region of the
screenshot is blank (no pixel variance, or no right-hand blue / left-hand orange / object
grey pixels).
"""
import argparse
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

BAR_FILL = "#4C72B0"
WINDOW = (1280, 1000)


def chromium_binary(given):
    for c in [given, os.environ.get("CHROMIUM"), "chromium", "chromium-browser", "google-chrome"]:
        if c and shutil.which(c):
            return shutil.which(c)
    sys.exit("check_report: no chromium found (apt-get install -y chromium)")


def run_chromium(binary, url, extra):
    profile = tempfile.mkdtemp(prefix="bimanus-chromium-")
    cmd = [
        binary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-extensions", f"--user-data-dir={profile}", "--use-gl=swiftshader",
        "--enable-unsafe-swiftshader", "--force-device-scale-factor=1", "--hide-scrollbars",
        f"--window-size={WINDOW[0]},{WINDOW[1]}", "--virtual-time-budget=5000",
        "--enable-logging=stderr", "--v=0", *extra, url,
    ]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    return p


def decode_png(path):
    """(width, height, rows of RGB tuples) of an 8-bit RGB or RGBA PNG."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    w, h, depth, colour, _, _, interlace = ihdr
    if depth != 8 or colour not in (2, 6) or interlace:
        raise ValueError(f"unsupported PNG (depth {depth}, colour type {colour}, interlace {interlace})")
    bpp = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev, i = [], bytearray(stride), 0
    for _ in range(h):
        f = raw[i]
        line = bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[x] = (line[x] + pr) & 255
        rows.append([tuple(line[x:x + 3]) for x in range(0, stride, bpp)])
        prev = line
    return w, h, rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("report_dir")
    ap.add_argument("--screenshot", default=None, help="where to keep the screenshot (default REPORT_DIR/screenshot.png)")
    ap.add_argument("--chromium", default=None)
    args = ap.parse_args()
    index = os.path.abspath(os.path.join(args.report_dir, "index.html"))
    if not os.path.isfile(index):
        sys.exit(f"check_report: {index} does not exist")
    shot = os.path.abspath(args.screenshot or os.path.join(args.report_dir, "screenshot.png"))
    binary = chromium_binary(args.chromium)
    url = "file://" + index
    failures = []

    p = run_chromium(binary, url, ["--dump-dom"])
    dom = p.stdout
    if p.returncode != 0 or "<body" not in dom:
        sys.exit(f"check_report: chromium --dump-dom failed (rc {p.returncode}):\n{p.stderr[-3000:]}")
    console = [l for l in p.stderr.splitlines() if "CONSOLE" in l]
    for l in console:
        if re.search(r"Uncaught|TypeError|ReferenceError|SyntaxError|bimanus-viewer: .*(error|failed to)|bimanus-viewer: \d+ ok, [1-9]", l):
            failures.append("console: " + l.strip())
    if not any("bimanus-viewer:" in l for l in console):
        print("note: the viewer's console line was not in chromium's log (logging may be off); relying on the DOM")

    body = re.search(r"<body([^>]*)>", dom).group(1)
    if "data-js-errors" in body:
        failures.append("JavaScript errors: " + re.search(r'data-js-errors="([^"]*)"', body).group(1))
    canvases = re.findall(r"<canvas[^>]*>", dom)
    statuses = [re.search(r'data-status="([^"]*)"', c) for c in canvases]
    bad = [c for c, s in zip(canvases, statuses) if not s or s.group(1) != "ok"]
    if not canvases:
        failures.append("no viewer canvases")
    if bad:
        failures.append(f"{len(bad)} of {len(canvases)} viewers not ok: {bad[:3]}")
    renderers = sorted(set(re.findall(r'data-renderer="([^"]*)"', dom)))
    ok_attr = re.search(r'data-viewers-ok="(\d+)"', body)
    if not ok_attr or int(ok_attr.group(1)) != len(canvases):
        failures.append(f"data-viewers-ok {ok_attr and ok_attr.group(1)} != {len(canvases)} canvases")

    # Histograms: each figure.hist holds an SVG with bars of non-zero height.
    figures = re.findall(r'<figure class="hist" data-metric="([^"]+)">(.*?)</figure>', dom, re.S)
    metrics = {m for m, _ in figures}
    for need in ["shape_complementarity", "fc_residual", "sigma_min", "torque_t", "score",
                 "shake_max_translation", "shake_max_rotation"]:
        if need not in metrics:
            failures.append(f"histogram {need} missing")
    for m, svg in figures:
        bars = [r for r in re.findall(r"<rect[^>]*>", svg) if f'fill="{BAR_FILL}"' in r]
        heights = [float(re.search(r'height="([\d.]+)"', r).group(1)) for r in bars]
        if not any(h > 0 for h in heights):
            failures.append(f"histogram {m}: no bar of non-zero height")
    gallery = re.findall(r'<div class="card" data-pair="([^"]+)"', dom)
    if not gallery:
        failures.append("gallery is empty")

    # Screenshot: the featured viewer's region must show a rendered scene.
    featured = re.search(r'<div class="featured" id="featured"><canvas[^>]*data-rect="(\d+),(\d+),(\d+),(\d+)"', dom)
    p2 = run_chromium(binary, url, [f"--screenshot={shot}"])
    if p2.returncode != 0 or not os.path.isfile(shot):
        failures.append(f"screenshot failed (rc {p2.returncode})")
    elif not featured:
        failures.append("featured viewer has no data-rect")
    else:
        x, y, w, h = map(int, featured.groups())
        W, H, rows = decode_png(shot)
        px = [rows[j][i] for j in range(y, min(y + h, H), 2) for i in range(x, min(x + w, W), 2)]
        if not px:
            failures.append(f"featured viewer region {x},{y},{w},{h} is outside the {W}x{H} screenshot")
        else:
            lum = [0.299 * r + 0.587 * g + 0.114 * b for r, g, b in px]
            mean = sum(lum) / len(lum)
            var = sum((l - mean) ** 2 for l in lum) / len(lum)
            blue = sum(1 for r, g, b in px if b > 120 and b > r + 50 and b > g + 30)
            orange = sum(1 for r, g, b in px if r > 150 and r > g + 40 and g > b + 20)
            grey = sum(1 for r, g, b in px if max(r, g, b) - min(r, g, b) < 12 and 60 < r < 200)
            print(f"screenshot {shot}: region {x},{y},{w}x{h}: luminance variance {var:.1f}, "
                  f"blue {blue}, orange {orange}, grey {grey} of {len(px)} sampled pixels")
            if var < 10:
                failures.append(f"featured viewer region is blank (variance {var:.2f})")
            for name, n in [("right-hand blue", blue), ("left-hand orange", orange), ("object grey", grey)]:
                if n < 20:
                    failures.append(f"featured viewer shows almost no {name} pixels ({n})")

    print(f"report {index}: {len(canvases)} viewers ({', '.join(renderers) or 'none'}), "
          f"{len(figures)} histograms, {len(gallery)} gallery pairs, {len(dom) / 1e6:.1f} MB DOM")
    if failures:
        for f in failures:
            print("FAIL:", f)
        return 1
    print("check_report: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
