#!/usr/bin/env bash
# B-mode images must not depend on the CPU. sim/ultrasound.cpp's per-scatterer loops are cloned
# per instruction set (target_clones: avx512f / avx2 / default) and the machine picks the clone.
# us_image_hashes renders 16 frames with the library (the best clone this CPU has);
# us_image_hashes_baseline renders them with sim/ultrasound.cpp built without clones (baseline
# x86-64 code). Their image and envelope bytes must be the same (an FMA contraction in one clone,
# for example, would change the speckle at float rounding). Usage: ultrasound_isa_test.sh BIN_DIR
set -euo pipefail
bin=${1:-build/bin}
cpu=$(grep -m1 -o -w 'avx512f' /proc/cpuinfo || grep -m1 -o -w 'avx2' /proc/cpuinfo || echo baseline)
a=$("$bin/us_image_hashes")
b=$("$bin/us_image_hashes_baseline")
n=$(printf '%s\n' "$a" | wc -l)
if [ "$n" -ne 16 ]; then
  echo "FAIL: us_image_hashes printed $n frames, expected 16" >&2
  exit 1
fi
if [ "$a" != "$b" ]; then
  echo "FAIL: the $cpu clones and the baseline code render different images:" >&2
  diff <(printf '%s\n' "$a") <(printf '%s\n' "$b") >&2 || true
  exit 1
fi
echo "ok: 16 frames byte-identical between the $cpu clones and the baseline code"
