#!/bin/bash
# MPI scaling table of docs/performance.md: the same reconstruction with P = 1
# (2 OpenMP threads), 2 and 4 ranks (1 thread each), timers from --log-json.
# Usage: bench/mpi_scaling.sh [build dir] (run from the repository root).
set -e
B=${1:-build}/src/nebula3d
D=$(pwd)/data
W=$(mktemp -d)
B=$(realpath $B)
cd $W
for P in 1 2 4; do
  T=$(( P == 1 ? 2 : 1 ))
  if [ $P = 1 ]; then
    OMP_NUM_THREADS=2 /usr/bin/time -f "maxrss_kb=%M" $B reconstruct $D/bipolar.png -o $W/sc$P.nrrd --size 96 --views 96 --iterations 10 --inner 2 --tau 0 --log-json $W/sc$P.json 2>&1 | grep -E "phases|maxrss|estimated"
  else
    OMP_NUM_THREADS=1 mpiexec -np $P --oversubscribe --allow-run-as-root /usr/bin/time -f "maxrss_kb=%M" $B reconstruct $D/bipolar.png -o $W/sc$P.nrrd --size 96 --views 96 --iterations 10 --inner 2 --tau 0 --log-json $W/sc$P.json 2>&1 | grep -E "phases|maxrss|estimated"
  fi
  python3 -c "import json;t=json.load(open('$W/sc$P.json'))['timers'];print('P=$P',t)"
done
