#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz/ (clang-14, -fsanitize=fuzzer,address,undefined)
# in their own build directory and runs each one from its committed corpus for a budget.
# Usage: tools/fuzz.sh [SECONDS_PER_TARGET (default 60)] [RUNS_PER_TARGET (default 1000000)]
#   Each target stops at RUNS executions or SECONDS, whichever comes first; a crash, leak or
#   sanitizer report fails the script (exit 1) and leaves the reproducer in build-fuzz/crashes/.
#   New corpus entries go to build-fuzz/corpus/ (merge the interesting ones into
#   tests/fuzz/corpus/ by hand, small). Env: FUZZ_BUILD_DIR, FUZZ_TARGETS ("lcm config follower").
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-60}
RUNS=${2:-1000000}
B=${FUZZ_BUILD_DIR:-build-fuzz}
TARGETS=${FUZZ_TARGETS:-"lcm config follower"}
mkdir -p "$B"
command -v clang++-14 > /dev/null || { echo "fuzz: clang++-14 missing (tools/setup.sh installs it)"; exit 2; }
cmake -S tests/fuzz -B "$B" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_CXX_COMPILER_LAUNCHER="$(command -v ccache || true)" > "$B/cmake.log" 2>&1 \
  || { cat "$B/cmake.log"; exit 1; }
cmake --build "$B" -j"${FUZZ_JOBS:-2}" > "$B/build.log" 2>&1 || { tail -50 "$B/build.log"; exit 1; }
mkdir -p "$B/crashes"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:malloc_context_size=0:quarantine_size_mb=16
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
status=0
for t in $TARGETS; do
  mkdir -p "$B/corpus/$t"
  log="$B/fuzz_$t.log"
  # every input that once crashed a target is replayed first (they are gtest regressions too)
  regs=$(ls tests/fuzz/regressions/${t}_* 2> /dev/null || true)
  if [ -n "$regs" ] && ! "$B/fuzz_$t" $regs > "$B/regressions_$t.log" 2>&1; then
    echo "fuzz: $t fails a regression input"; tail -30 "$B/regressions_$t.log"; status=1
  fi
  echo "fuzz: $t for up to $RUNS runs / $SECONDS_PER_TARGET s"
  if ! "$B/fuzz_$t" -runs="$RUNS" -max_total_time="$SECONDS_PER_TARGET" -max_len="${FUZZ_MAX_LEN:-512}" \
       -artifact_prefix="$B/crashes/${t}_" -print_final_stats=1 \
       "$B/corpus/$t" "tests/fuzz/corpus/$t" > "$log" 2>&1; then
    echo "fuzz: $t FAILED (see $log and $B/crashes/)"; tail -30 "$log"; status=1
  fi
  runs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo 0)
  echo "fuzz: $t: $runs executions, $(ls "$B/crashes" | grep -c "^${t}_" || true) crash files"
done
exit $status
