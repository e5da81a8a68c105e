#!/usr/bin/env python3
"""Two runs of bench/photo_lines.sh against each other, per photograph: the
worst lines and worst streaks of the three novel views, the Earth view's error
against the input as reconstructed, the nebula's flux kept and the detail ratio
(compare --json) and the reconstruct time, then the sum of the worst lines and
how many photographs moved.

A change of seed alone (`--seed 7` against the default 1) moved the sum of
the worst lines 38.31 -> 38.54, and single photographs by up to 0.95 (NGC
7293 2.05 -> 1.10; the median move 0.07) on 2026-12-23 (docs/gallery.md, "How
much a camera draw moves the figures"), so a change is judged against that
spread.
Usage: bench/photo_lines_compare.py NEW_DIR BASE_DIR
"""
import json
import re
import sys
from pathlib import Path


def load(folder):
    folder = Path(folder)
    figures = {}
    for f in sorted(folder.glob("*.compare.json")):
        c = json.loads(f.read_text())
        nv = c["novel_views"]
        figures[f.name[: -len(".compare.json")]] = (max(v["lines"] for v in nv), max(v["streak_ratio"] for v in nv),
                                                 c["earth_displayed_error_input_as_reconstructed"],
                                                 c["nebula_flux_kept"], c["detail"])
    times = {}
    t = folder / "times"
    if t.exists():
        for line in t.read_text().splitlines():
            m = re.match(r"(\S+): ([0-9.]+) s, peak RSS ([0-9]+) KB", line)
            if m:
                times[m.group(1)] = float(m.group(2))
    return figures, times


if len(sys.argv) != 3:
    sys.exit("usage: bench/photo_lines_compare.py NEW_DIR BASE_DIR")
new, new_t = load(sys.argv[1])
base, base_t = load(sys.argv[2])
names = sorted(set(new) & set(base))
if not names:
    sys.exit("bench/photo_lines_compare.py: no photograph is in both folders")
print("| photograph | worst lines | worst streaks | Earth vs input as reconstructed | flux kept | detail | time, s |")
print("|---|---|---|---|---|---|---|")
fell = rose = 0
for n in names:
    a, b = new[n], base[n]
    fell += a[0] < b[0] - 0.005
    rose += a[0] > b[0] + 0.005
    t = f"{base_t[n]:.1f} → {new_t[n]:.1f}" if n in base_t and n in new_t else ""
    print(f"| {n} | {b[0]:.2f} → {a[0]:.2f} | {b[1]:.3f} → {a[1]:.3f} | {b[2]:.4f} → {a[2]:.4f} | "
          f"{b[3]:.3f} → {a[3]:.3f} | {b[4]:.2f} → {a[4]:.2f} | {t} |")
print(f"\nΣ worst lines {sum(base[n][0] for n in names):.2f} → {sum(new[n][0] for n in names):.2f} "
      f"over {len(names)} photographs: lower on {fell}, higher on {rose}")
