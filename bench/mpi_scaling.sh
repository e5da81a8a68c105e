#!/bin/bash
# MPI scaling table of docs/performance.md: the same reconstruction with P = 1
# (2 OpenMP threads), 2 and 4 ranks (1 thread each), timers from --log-json.
# Usage: bench/mpi_scaling.sh [build dir] (run from the repository root).
set -e
B=$(realpath "${1:-build}/src/nebula3d")
D=$(pwd)/data
W=$(mktemp -d)
cd "$W"
for P in 1 2 4; do
  run=""
  threads=2
  if [ "$P" != 1 ]; then run="mpiexec -np $P --oversubscribe --allow-run-as-root"; threads=1; fi
  OMP_NUM_THREADS=$threads $run /usr/bin/time -f "maxrss_kb=%M" "$B" reconstruct "$D/bipolar.png" -o "$W/sc$P.nrrd" \
    --size 96 --views 96 --iterations 10 --inner 2 --tau 0 --log-json "$W/sc$P.json" 2>&1 | grep -E "phases|maxrss|estimated"
  python3 -c "import json;t=json.load(open('$W/sc$P.json'))['timers'];print('P=$P',t)"
done
