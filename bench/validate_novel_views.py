#!/usr/bin/env python3
"""Novel views against the truth (issue #23 item 7; docs/validation.md).

Approximately symmetric phantoms (off-axis clumps, lopsided brightness, a
shell with a gap, an ellipsoid flattened along the line of sight) are seen
only in their Earth view, reconstructed as a photograph would be (the
default run, the held preview `iterations=0`, and the bare symmetric
inversion `iterations=0, inner=0`), and rendered at the Earth view and four
novel directions. Prints each render's relative L2 error against the
truth's render (the orthographic emission render is the projection).

It also prints a floor that no reconstruction from the Earth view can beat.
A twin with the same Earth view (the phantom mirrored front to back, and for
the ellipsoid also the phantom stretched in depth with its emission divided
by the stretch) gets the same reconstruction E, whatever the method. In each
view v, with errors e = |E - T| / |T| and e' = |E - T'| / |T'| against the
phantom T and its twin T',
    |T - T'| <= |E - T| + |E - T'| = e |T| + e' |T'|,
so the twins' error averaged with the weights |T|, |T'| is at least
|T - T'| / (|T| + |T'|). The mirrored twin's two norms agree to 0.5 %, so this
is nearly the plain average, and the twins' mean (T + T') / 2 attains it.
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
floors = []


def stretched(volume, s):
    """The volume stretched by s along z (axis 0) about the centre, its emission divided by s."""
    m = volume.shape[0]
    z = (np.arange(m) - 0.5 * (m - 1)) / s + 0.5 * (m - 1)  # where each output voxel samples
    k = np.clip(np.floor(z).astype(int), 0, m - 2)
    f = (z - k)[:, None, None]
    inside = ((z >= 0) & (z <= m - 1))[:, None, None]
    return np.ascontiguousarray(inside * ((1 - f) * volume[k] + f * volume[k + 1]) / s, dtype=np.float32)


def floor(truth, twin):
    """Per novel direction, |T - T'| / (|T| + |T'|) of the renders."""
    out = []
    for a, e in directions[1:]:
        t, u = nebula3d.render(truth, azimuth=a, elevation=e), nebula3d.render(twin, azimuth=a, elevation=e)
        out.append(float(np.linalg.norm(t - u) / (np.linalg.norm(t) + np.linalg.norm(u))))
    return out

print(f"relative L2 error of the render against the truth's, {n}^3; directions (azimuth, elevation): {directions}")
with tempfile.TemporaryDirectory() as tmp:
    for phantom, symmetry in phantoms:
        path = os.path.join(tmp, phantom + ".nrrd")
        subprocess.run([exe, "phantom", phantom, "--size", str(n), "-o", path], check=True)
        truth = nebula3d.read_volume(path)
        earth = nebula3d.project(truth, nebula3d.symmetry_views(symmetry, 1, n)[:1])[0]
        truth_views = [nebula3d.render(truth, azimuth=a, elevation=e) for a, e in directions]
        # The twins: mirrored in depth; the ellipsoid (depth semi-axis 0.4) also
        # stretched to the depth a sphere of its sky axes' mean radius would have.
        twins = [("mirrored", np.ascontiguousarray(truth[::-1]))]
        if phantom == "ellipsoid":
            twins.append(("depth 0.57", stretched(truth, 0.57 / 0.4)))
        best = None
        for label, twin in twins:
            f = floor(truth, twin)
            if best is None or np.mean(f) > np.mean(best):
                best = f
            print(f"{phantom:17s} {'floor, ' + label:15s}              " + " ".join(f"{v:.3f}" for v in f) +
                  f"  mean {np.mean(f):.3f}")
        floors.append(float(np.mean(best)))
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
f = float(np.mean(floors))
print(f"mean novel-view error over the phantoms: default {d:.3f}, held preview {h:.3f}, bare inversion {b:.3f}; "
      f"default / held {d / h:.2f}, default / bare {d / b:.2f}; floor {f:.3f} ({f / b:.2f} of the bare inversion)")
