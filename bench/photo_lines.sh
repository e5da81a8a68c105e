#!/usr/bin/env bash
# The 32 photographs of docs/gallery.md "Lines" (the gallery's 13 and 19 more
# from stellarium-data), each reconstructed with its symmetry and `compare`d:
# OUT/NAME.{nrrd,log.json,compare.json,_sheet.png} and OUT/times (the whole
# reconstruct command: seconds, peak RSS), named as scripts/gallery names
# them, so `scripts/gallery_table.py OUT OUT/times` gives the gallery's
# figures table for all 32. bench/photo_lines_compare.py tabulates two such
# folders against each other.
# Usage: [LIST=more|wide|fourteen] bench/photo_lines.sh OUT [reconstruct options...]
#   e.g. bench/photo_lines.sh out/lines_base
#        bench/photo_lines.sh out/lines_seed7 --seed 7
# KEEP_VOLUMES=0 deletes each volume after its compare (a 512³ colour volume
# is 1.6 GB; the 32 take 13 GB).
# LIST=more takes 16 other photographs instead, none of them tuned on
# (docs/gallery.md "Halos and spikes that stop at the nebula"): small nebulae
# in star fields, a supernova remnant, a bubble, a one-sided arc.
# LIST=wide takes 22 more (docs/gallery.md "Twenty-two more photographs"):
# three planetaries, a bipolar, and HII regions, bubbles and remnants, most of
# them 1024² and larger than the 512³ cap (use KEEP_VOLUMES=0).
# LIST=fourteen takes the 14 of docs/gallery.md "Fourteen more photographs":
# Messier HII regions, reflection nebulae, Eta Carinae, the Rosette, the
# Crescent, the Medusa and three planetaries, most of them frame-filling.
# About 10 minutes on 2 cores (LIST=more: 3; LIST=wide: 13; LIST=fourteen: 3).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { echo "usage: bench/photo_lines.sh OUT [reconstruct options...]" >&2; exit 2; }
out=$1; shift
options=("$@")
bin=${NEB_EXE:-build/src/nebula3d}
src=/usr/share/stellarium/nebulae/default
[ -d "$src" ] || { echo "bench/photo_lines.sh: $src is missing (apt-get install stellarium-data)" >&2; exit 1; }
mkdir -p "$out"
: > "$out/times"
# The gallery's 13 (scripts/gallery_photos) and 19 more.
mapfile -t photos < <(grep -v "^#" scripts/gallery_photos)
photos+=("n7009 axial" "n6826 axial" "n7662 spherical" "m76-vasey axial" "m97dumont spherical"
         "n2392-vasey spherical" "n6781 spherical" "n7027 axial" "n3242 axial" "ic3568 spherical"
         "n2440 axial" "n6210 axial" "n6369 spherical" "ic4593 spherical" "n40 spherical"
         "abell31 spherical" "n1514-vasey spherical" "n6891 spherical" "n7008-vasey axial")
if [ "${LIST:-lines}" = more ]; then
  photos=("m1dumont axial" "n7635-vasey spherical" "n6818 spherical" "n6572 axial" "n6905 axial" "n7354 spherical"
          "n6741 axial" "n6751 spherical" "n1501 spherical" "n1535 spherical" "n2022 spherical" "red_rectangle axial"
          "n6537 axial" "n5189 axial" "sh2-188-vasey spherical" "abell33 spherical")
fi
if [ "${LIST:-lines}" = wide ]; then
  photos=("n6309 axial" "sh2-106 axial" "n6884 spherical" "n7000 spherical" "n7129 spherical" "n7380 spherical"
          "n7538 spherical" "n6960 spherical" "sh2-101-vasey spherical" "sh2-132 spherical" "sh2-136 spherical"
          "sh2-240 spherical" "sh2-308 spherical" "ic405-vasey spherical" "ic434 spherical" "ic443-vasey spherical"
          "ic5146 spherical" "ic4592 spherical" "n6188 spherical" "n2174-vasey spherical" "n1931 spherical"
          "abell85 spherical")
fi
if [ "${LIST:-lines}" = fourteen ]; then
  photos=("m42 spherical" "m8 spherical" "m16 spherical" "m17 spherical" "m20 spherical" "m78 spherical"
          "etaCarinae spherical" "n6888 spherical" "Medusa-vasey spherical" "n2244 spherical" "n6563 axial"
          "n6445 axial" "calabash axial" "n7023 spherical")
fi
for spec in "${photos[@]}"; do
  read -r name sym <<< "$spec"
  axis=(); [ "$sym" = axial ] && axis=(--axis-angle auto)
  /usr/bin/time -a -o "$out/times" -f "$name: %e s, peak RSS %M KB" \
    "$bin" reconstruct "$src/$name.png" -o "$out/$name.nrrd" --symmetry "$sym" "${axis[@]}" -q \
    --log-json "$out/$name.log.json" "${options[@]}"
  "$bin" compare "$src/$name.png" "$out/$name.nrrd" -o "$out/${name}_sheet.png" --tile 256 \
    --json "$out/$name.compare.json" > /dev/null
  [ "${KEEP_VOLUMES:-1}" = 0 ] && rm -f "$out/$name.nrrd"
done
echo "bench/photo_lines.sh: ${#photos[@]} photographs in $out"
