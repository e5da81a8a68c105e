#!/usr/bin/env python3
"""Novel views against the truth (issue #23 item 7; docs/validation.md).

Approximately symmetric phantoms (off-axis clumps, lopsided brightness, a
shell with a gap, an ellipsoid flattened along the line of sight) are seen
only in their Earth view, reconstructed as a photograph would be (the
default run, the held preview `iterations=0`, and the bare symmetric
inversion `iterations=0, inner=0`), and rendered at the Earth view and four
novel directions. Prints each render's relative L2 error against the
truth's render (the orthographic emission render is the projection).
Usage: PYTHONPATH=build/python /usr/bin/python3 bench/validate_novel_views.py [N]
"""
import os
import subprocess
import sys
import tempfile

import numpy as np

import nebula3d

n = int(sys.argv[1]) if len(sys.argv) > 1 else 64
exe = os.environ.get("NEB_EXE", "build/src/nebula3d")
phantoms = [("bipolar-clumps", "axial"), ("bipolar-lopsided", "axial"), ("shell-gap", "spherical"),
            ("ellipsoid", "spherical")]
directions = [(0, 0), (90, 0), (45, 30), (0, 90), (135, -30)]  # the Earth view, then four novel ones
runs = [("default", {}), ("held preview", {"iterations": 0}), ("bare inversion", {"iterations": 0, "inner": 0})]

totals = {name: [] for name, _ in runs}
print(f"relative L2 error of the render against the truth's, {n}^3; directions (azimuth, elevation): {directions}")
with tempfile.TemporaryDirectory() as tmp:
    for phantom, symmetry in phantoms:
        path = os.path.join(tmp, phantom + ".nrrd")
        subprocess.run([exe, "phantom", phantom, "--size", str(n), "-o", path], check=True)
        truth = nebula3d.read_volume(path)
        earth = nebula3d.project(truth, nebula3d.symmetry_views(symmetry, 1, n)[:1])[0]
        truth_views = [nebula3d.render(truth, azimuth=a, elevation=e) for a, e in directions]
        for name, extra in runs:
            options = dict(size=n, crop="none", keep_stars=True, no_background=True, linear=True, symmetry=symmetry)
            if symmetry == "axial":
                options["axis_angle"] = 0
            options.update(extra)
            x = nebula3d.reconstruct(earth, **options)
            errors = [float(np.linalg.norm(nebula3d.render(x, azimuth=a, elevation=e) - t) / np.linalg.norm(t))
                      for (a, e), t in zip(directions, truth_views)]
            novel = float(np.mean(errors[1:]))
            totals[name].append(novel)
            print(f"{phantom:17s} {name:15s} Earth {errors[0]:.3f}  novel " +
                  " ".join(f"{v:.3f}" for v in errors[1:]) + f"  mean {novel:.3f}")
d, h, b = (float(np.mean(totals[k])) for k in ("default", "held preview", "bare inversion"))
print(f"mean novel-view error over the phantoms: default {d:.3f}, held preview {h:.3f}, bare inversion {b:.3f}; "
      f"default / held {d / h:.2f}, default / bare {d / b:.2f}")
