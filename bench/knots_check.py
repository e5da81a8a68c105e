#!/usr/bin/env python3
"""Nebular knots kept (issue #23 item 1; docs/validation.md, "Stars").

Reconstructs NGC 7009 (stellarium-data's n7009.png, the Saturn Nebula) at the
defaults and measures how much of the red flux of its two ansae (the end
knots) the default Earth view keeps: the red channel summed over a box about
each ansa, in the photograph and in the Earth-view render at the volume's
pixel grid (one voxel per photograph pixel here), the render's exposure fitted
to the photograph over the framed region in linear light (as compare does).
Usage: PYTHONPATH=build/python /usr/bin/python3 bench/knots_check.py
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

import nebula3d

exe = os.environ.get("NEB_EXE", "build/src/nebula3d")
photo = "/usr/share/stellarium/nebulae/default/n7009.png"
# The ansae's boxes in the 256² photograph (columns, rows from the top).
boxes = {"east ansa (left)": (72, 94, 102, 126), "west ansa (right)": (160, 182, 128, 152)}
with tempfile.TemporaryDirectory() as tmp:
    vol, log, earth = (os.path.join(tmp, f) for f in ("n7009.nrrd", "n7009.log.json", "earth.fits"))
    subprocess.run([exe, "reconstruct", photo, "-o", vol, "--symmetry", "axial", "--axis-angle", "auto", "-q",
                    "--log-json", log], check=True)
    subprocess.run([exe, "render", vol, "-o", earth, "--view", "earth"], check=True)
    x0, y0, x1, y1 = json.load(open(log))["input_box"]
    ph = nebula3d.read_image(photo)
    e = nebula3d.read_image(earth)
    if e.shape[0] != y1 - y0 or e.shape[1] != x1 - x0:
        sys.exit(f"the Earth view is {e.shape[1]}x{e.shape[0]}, the framed region {x1 - x0}x{y1 - y0}: not one voxel a pixel")
    p = ph[y0:y1, x0:x1]
    e = e * (p * e).sum() / (e * e).sum()
    worst = 1e9
    for name, (a, b, c, d) in boxes.items():
        pr, er = ph[c:d, a:b, 0].sum(), e[c - y0:d - y0, a - x0:b - x0, 0].sum()
        worst = min(worst, er / pr)
        print(f"{name}: red flux {pr:.1f} in the photograph, {er:.1f} in the Earth view: {100 * er / pr:.0f} % kept")
    print(f"least kept: {100 * worst:.0f} % (issue #23 asks for at least 80 %)")
