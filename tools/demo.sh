#!/usr/bin/env bash
# The README's main job: set up, build, and run the default scenario into out/demo
# (summary.json, state.csv, frames/, video, LCM log).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.configure.log 2>&1 || { cat build.configure.log; exit 1; }
cmake --build build -j"$(nproc)" --target vhmmt
./build/bin/vhmmt run "${1:-scenarios/demo.yaml}" --out "${2:-out/demo}"
