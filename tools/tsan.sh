#!/usr/bin/env bash
# ThreadSanitizer job (run by .ci/run): Algorithm 1's IK thread -> lock-free queue -> control
# thread hand-over, and the newest-goal queue, built with -fsanitize=thread and run. controllers/
# needs no MuJoCo, so this builds in a minute without sanitised copies of the big libraries.
set -euo pipefail
cd "$(dirname "$0")/.."
out=build-tsan
mkdir -p "$out"
flags="-std=c++17 -O1 -g -fsanitize=thread -I. -I/usr/include/eigen3 $(pkg-config --cflags urdfdom)"
libs="$(pkg-config --libs urdfdom) -lnlopt -lgtest -lgtest_main -lpthread"
for t in joint_impedance goal_queue; do
  g++ $flags controllers/*.cpp "tests/controllers/${t}_test.cpp" -o "$out/tsan_$t" $libs
  TSAN_OPTIONS="halt_on_error=1" "$out/tsan_$t"
done
echo "tsan: 2 passed, 0 failed"
