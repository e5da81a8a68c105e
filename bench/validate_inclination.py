#!/usr/bin/env python3
"""--inclination against the truth (issue #26; docs/validation.md).

The bipolar phantom with its axis leaning 30 degrees toward the observer
(`bipolar-inclined`) is seen only in its Earth view and reconstructed as a
photograph is, with the right inclination and with 0 (today's sky-plane
axis), each from the symmetric inversion (init abel) and from zero; four
novel directions are scored against the truth's renders (relative L2).
Usage: PYTHONPATH=build/python /usr/bin/python3 bench/validate_inclination.py [N]
"""
import os
import subprocess
import sys
import tempfile

import numpy as np

import nebula3d

n = int(sys.argv[1]) if len(sys.argv) > 1 else 64
exe = os.environ.get("NEB_EXE", "build/src/nebula3d")
directions = [(0, 0), (90, 0), (45, 30), (0, 90), (135, -30)]
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "tilted.nrrd")
    subprocess.run([exe, "phantom", "bipolar-inclined", "--size", str(n), "-o", path], check=True)
    truth = nebula3d.read_volume(path)
    earth = nebula3d.project(truth, nebula3d.symmetry_views("axial", 1, n)[:1])[0]
    truth_views = [nebula3d.render(truth, azimuth=a, elevation=e) for a, e in directions]
    results = {}
    for inclination in (30, 0):
        for init in ("auto", "abel", "zero"):
            x = nebula3d.reconstruct(earth, size=n, crop="none", keep_stars=True, no_background=True, linear=True,
                                     symmetry="axial", axis_angle=0, inclination=inclination, init=init)
            errors = [float(np.linalg.norm(nebula3d.render(x, azimuth=a, elevation=e) - t) / np.linalg.norm(t))
                      for (a, e), t in zip(directions, truth_views)]
            results[(inclination, init)] = float(np.mean(errors[1:]))
            print(f"inclination {inclination:2d}, init {init}: Earth {errors[0]:.3f}  novel " +
                  " ".join(f"{v:.3f}" for v in errors[1:]) + f"  mean {results[(inclination, init)]:.3f}")
print(f"the defaults (init auto: the inversion, swept about the inclined axis): {results[(30, 'auto')]:.3f} against "
      f"{results[(0, 'auto')]:.3f}, {results[(30, 'auto')] / results[(0, 'auto')]:.2f}x")
print(f"novel-view error with the right inclination over the same run at 0: abel {results[(30, 'abel')] / results[(0, 'abel')]:.2f}, "
      f"zero {results[(30, 'zero')] / results[(0, 'zero')]:.2f} (asked: at most 0.5)")
