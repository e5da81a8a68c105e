#!/usr/bin/env python3
"""The figures table of docs/gallery.md from scripts/gallery's output folder:
compare's JSON and the reconstruction's log per photograph, and the times
that scripts/gallery printed (its stdout, given as the second argument)."""
import json
import re
import sys
from pathlib import Path

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/gallery")
times = {}
if len(sys.argv) > 2:
    for line in Path(sys.argv[2]).read_text().splitlines():
        m = re.match(r"(\S+): ([0-9.]+) s, peak RSS ([0-9]+) KB", line)
        if m:
            times[m.group(1)] = (float(m.group(2)), int(m.group(3)) / 1024)
print("| photograph | region → N | Earth vs input as reconstructed | detail | stars gone | clutter (3 novel views) | streaks (3) | lines (3) | time, peak RSS |")
print("|---|---|---|---|---|---|---|---|---|")
for cj in sorted(out.glob("*.compare.json")):
    name = cj.name[: -len(".compare.json")]
    c = json.loads(cj.read_text())
    log = json.loads((out / f"{name}.log.json").read_text())
    b = log["input_box"]
    nv = c["novel_views"]
    clutter = " / ".join(f"{100 * v['clutter']:.2f}" for v in nv)
    streaks = " / ".join(f"{v['streak_ratio']:.2f}" for v in nv)
    lines = " / ".join(f"{v['lines']:.2f}" for v in nv)
    ps, pr = c["point_sources_photo"], c["point_sources_render"]
    gone = 100.0 * (ps - pr) / ps if ps else 100.0
    t = times.get(name)
    tt = f"{t[0]:.1f} s, {t[1]:.0f} MiB" if t else ""
    print(f"| {name} | {b[2] - b[0]} px → {log['size']}³ | {c['earth_displayed_error_input_as_reconstructed']:.4f} | "
          f"{c['detail']:.2f} | {gone:.1f} % | {clutter} % | {streaks} | {lines} | {tt} |")
