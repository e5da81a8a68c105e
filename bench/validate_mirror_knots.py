#!/usr/bin/env python3
"""Synthetic bipolar nebulae with compact features, run through `reconstruct` at the defaults
(docs/validation.md, "Compact features in mirror pairs"): an hourglass (a cone wall, σ 2 px,
cut at 30 px along the axis) with an equatorial ring seen edge on (radius 12 px, tube σ w) or
with two ansae (knots of σ w on the axis at ±34 px), 96², at axis angles of 0–90°. The ring's
ends and the ansae are compact and, in a monochrome image, colourless, so the star detector can
take them; the figure is how many detections were removed and the Earth view's relative L2
error against the image (held preview, `--iterations 0`, `--crop none`, so the grid is the
image's).

Three sets:
  clean     the image as it is;
  stars     with sky noise (σ 1 % of the peak), a sky of 2 % and 25 field stars (σ 1.1 px), the
            error taken against the clean image away from the stars;
  pedestal  the ring at 30° on a raw pedestal, 1000 + 10 × the image with noise σ 5, against
            the clean image (its noise floor: the pedestal-subtracted image, 0.055).
Usage: PYTHONPATH=build/python /usr/bin/python3 bench/validate_mirror_knots.py [clean|stars|pedestal]
(about 20 s for all three; NEB_EXE names the binary, default build/src/nebula3d).
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

import nebula3d as nb

exe = os.environ.get("NEB_EXE", "build/src/nebula3d")
N = 96
c = np.arange(N) - (N - 1) / 2
Z, Y, X = np.meshgrid(c, c, c, indexing="ij")


def earth_view(kind, theta, w):
    """The object's line integrals along z, rows from the top."""
    t = np.radians(theta)
    ax, ay = -np.sin(t), np.cos(t)
    s = X * ax + Y * ay
    rho = np.sqrt((X - s * ax) ** 2 + (Y - s * ay) ** 2 + Z**2)
    v = np.exp(-((rho - 0.55 * np.abs(s) - 3) ** 2) / 8) * (np.abs(s) < 30)
    if kind == "ring":
        v = v + 2 * np.exp(-((rho - 12) ** 2 + s**2) / (2 * w * w))
    else:
        v = v + 3 * sum(np.exp(-((s - e) ** 2 + rho**2) / (2 * w * w)) for e in (-34, 34))
    return v.astype(np.float32).sum(axis=0)[::-1].copy()


def run(img, folder):
    path = os.path.join(folder, "k.fits")
    nb.write_image(path, img.astype(np.float32))
    log = os.path.join(folder, "k.json")
    out = os.path.join(folder, "k.nrrd")
    subprocess.run([exe, "reconstruct", path, "-o", out, "--symmetry", "axial", "--axis-angle", "auto",
                    "--crop", "none", "--size", str(N), "--iterations", "0", "--log-json", log, "-q"],
                   check=True)
    return json.load(open(log)), nb.render(np.asarray(nb.read_volume(out)))


def error(a, b, where=None):
    if where is None:
        where = np.ones(a.shape, bool)
    return np.linalg.norm((a - b)[where]) / np.linalg.norm(b[where])


def main():
    sets = sys.argv[1:] or ["clean", "stars", "pedestal"]
    rng = np.random.default_rng(4)
    rows, cols = np.mgrid[0:N, 0:N]
    with tempfile.TemporaryDirectory() as folder:
        if "clean" in sets:
            print("clean: removed / found, Earth error, at each axis angle")
            for kind in ("ring", "ansae"):
                for w in (1.5, 2.5, 4.0):
                    cells = []
                    for theta in (0, 15, 30, 45, 60, 90):
                        img = earth_view(kind, theta, w)
                        log, e = run(img, folder)
                        cells.append(f"{theta}°: {log['stars_removed']}/{log['stars_found']} {error(e, img):.3f}")
                    print(f"  {kind:5s} w {w}: " + "  ".join(cells))
        if "stars" in sets:
            print("stars: removed / found (25 planted), Earth error against the clean image away from them")
            for kind in ("ring", "ansae"):
                for w in (1.5, 2.5):
                    cells = []
                    for theta in (0, 30, 60):
                        clean = earth_view(kind, theta, w)
                        peak = clean.max()
                        img = clean + rng.normal(0, 0.01 * peak, clean.shape) + 0.02 * peak
                        away = np.ones(clean.shape, bool)
                        for _ in range(25):
                            sx, sy = rng.uniform(3, N - 3, 2)
                            img = img + rng.uniform(0.2, 1.0) * peak * np.exp(
                                -((cols - sx) ** 2 + (rows - sy) ** 2) / (2 * 1.1**2))
                            away &= (cols - sx) ** 2 + (rows - sy) ** 2 > 16
                        log, e = run(img, folder)
                        cells.append(f"{theta}°: {log['stars_removed']}/{log['stars_found']} {error(e, clean, away):.3f}")
                    print(f"  {kind:5s} w {w}: " + "  ".join(cells))
        if "pedestal" in sets:
            prng = np.random.default_rng(7)
            clean = earth_view("ring", 30, 2.5)
            img = clean * 10 + 1000 + prng.normal(0, 5, clean.shape)
            log, e = run(img, folder)
            floor = error(np.maximum(0, img - np.median(img)) / 10, clean)
            print(f"pedestal: {log['stars_removed']}/{log['stars_found']} removed, Earth error {error(e / 10, clean):.3f} "
                  f"(noise floor {floor:.3f})")


if __name__ == "__main__":
    main()
