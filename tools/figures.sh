#!/usr/bin/env bash
# The README's table of measured figures, from the benchmarks and runs (so it cannot drift):
# builds what it needs, runs every benchmark, the demo with and without images, the teleop demo,
# the drift experiment, the regression suite and video renders at each resolution, then rewrites
# the README section between <!-- figures --> markers and docs/figures.json. ~5-10 min.
#   tools/figures.sh [OUT_DIR]      (default out/figures)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/figures}
mkdir -p "$OUT"
if [ ! -x build/bin/vhmmt ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > "$OUT/configure.log"
fi
cmake --build build -j"$(nproc)" --target vhmmt bench_physics bench_ik bench_otg bench_ultrasound bench_camera \
  bench_reslice bench_haptics bench_reference > "$OUT/build.log"
python3 tools/figures.py --out "$OUT"
python3 tools/regression_table.py
