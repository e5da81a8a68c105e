#!/usr/bin/env bash
# The one prepared check for a machine with a GPU (issue #14), ≤ 5 minutes:
# builds Release with CUDA for the device's architecture, runs the backend
# suite (GPU equals CPU to 1e-5), times A and Aᵀ at 256³ × 256 and 512³ × 512
# views, the paper's 512³ × 128 views × 40 iterations reconstruction, a 1024²
# render of 256³, and 1 against 2 GPUs when there are two; prints one table.
# Usage: bash bench/gpu_check.sh [BUILD_DIR]   (default build-gpu)
set -uo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build-gpu}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || { echo "no GPU (nvidia-smi failed)"; exit 1; }
start=$(date +%s)
# NEB_CUDA_ARCH overrides the architecture (e.g. 90 for an H100); native asks the device.
cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release -DNEB_CUDA=ON -DCMAKE_CUDA_ARCHITECTURES="${NEB_CUDA_ARCH:-native}" \
  -DNEB_PYTHON=OFF >"$dir.configure.log" 2>&1 || { tail -20 "$dir.configure.log"; exit 1; }
cmake --build "$dir" -j"$(nproc)" --target nebula3d backend_test backend_bench >"$dir.build.log" 2>&1 ||
  { tail -30 "$dir.build.log"; exit 1; }
echo "built in $(( $(date +%s) - start )) s"
"$dir/src/nebula3d" info
"$dir/tests/backend_test" 2>&1 | tail -25
bench="$dir/bench/backend_bench"
rows=()
run() { local line; line=$(timeout 240 "$@" 2>&1 | tail -1); echo "$line"; rows+=("$line"); }
run "$bench" project cpu 128 128
run "$bench" project cuda 256 256
run "$bench" project cuda 512 512
run "$bench" reconstruct cuda 512 128 40
run "$bench" render cpu 256 1024
run "$bench" render cuda 256 1024
gpus=$(nvidia-smi -L | wc -l)
if [ "$gpus" -ge 2 ] && command -v mpiexec >/dev/null; then
  run mpiexec --allow-run-as-root -n 2 "$bench" project cuda 512 512
  run mpiexec --allow-run-as-root -n 2 "$bench" reconstruct cuda 512 128 40
fi
echo
echo "| run | result |"
echo "|---|---|"
for r in "${rows[@]}"; do echo "| ${r%%:*} | ${r#*: } |"; done
echo "total $(( $(date +%s) - start )) s"
