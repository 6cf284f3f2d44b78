#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz/ (clang-14, -fsanitize=fuzzer,address,undefined)
# in their own build directory and runs each one from its committed corpus for a budget.
# Usage: tools/fuzz.sh [--help] [SECONDS_PER_TARGET] [RUNS_PER_TARGET (default 1000000)]
#   Each target stops at RUNS executions or its time cap, whichever comes first. Without
#   SECONDS_PER_TARGET every target has its own CI cap (below). FUZZ_LANES workers (2) take the
#   targets from a queue, longest first: at most 8 minutes; at the measured rates all six reach
#   10^6 on 2 free cores (tests/fuzz/README.md).
#   Every target reports its executions; a crash, leak or sanitizer report (or a failing
#   regression input) fails the script (exit 1) and leaves the reproducer in build-fuzz/crashes/.
#   New corpus entries go to build-fuzz/corpus/ (merge the interesting ones into
#   tests/fuzz/corpus/ by hand, small). Writes build-fuzz/fuzz_summary.csv
#   (target,executions,seconds,exec_per_s,cpu_s,exec_per_cpu_s,crash_files).
#   Env: FUZZ_BUILD_DIR, FUZZ_TARGETS (default all six), FUZZ_LANES (2), FUZZ_JOBS (build, 2).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--help" ] || [ "${1:-}" = "-h" ]; then sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0; fi
SECONDS_PER_TARGET=${1:-}
RUNS=${2:-1000000}
B=${FUZZ_BUILD_DIR:-build-fuzz}
TARGETS=${FUZZ_TARGETS:-"scenario follower phantom config lcmlog lcm"}  # longest first
LANES=${FUZZ_LANES:-2}
# time cap (s) and longest input (bytes) per target: each stops at RUNS executions, the cap only
# bounds a loaded machine. The two slowest targets run first, one per worker, with the largest
# caps; each worker then takes one of phantom / config and one of lcmlog / lcm (seconds each):
# the caps add up to 500-505 s per worker, so the step stays within 8.5 minutes however loaded
# the machine is (tests/fuzz/README.md: measured rates, and what a loaded machine buys).
declare -A BUDGET=([lcm]=30 [lcmlog]=45 [config]=150 [scenario]=310 [follower]=290 [phantom]=180)
declare -A MAXLEN=([lcm]=512 [lcmlog]=1024 [config]=512 [phantom]=768 [follower]=258 [scenario]=1024)
mkdir -p "$B"
command -v clang++-14 > /dev/null || { echo "fuzz: clang++-14 missing (tools/setup.sh installs it)"; exit 2; }
cmake -S tests/fuzz -B "$B" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_CXX_COMPILER_LAUNCHER="$(command -v ccache || true)" > "$B/cmake.log" 2>&1 \
  || { cat "$B/cmake.log"; exit 1; }
cmake --build "$B" -j"${FUZZ_JOBS:-2}" > "$B/build.log" 2>&1 || { tail -50 "$B/build.log"; exit 1; }
mkdir -p "$B/crashes"
# a small quarantine and no malloc fill: the YAML targets are allocation-bound (~25 % faster);
# use-after-free within the last 1 MB freed is still caught
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:malloc_context_size=0:quarantine_size_mb=1:max_malloc_fill_size=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

# fuzz_one TARGET: regressions, then the budgeted run; appends a row to the summary; rc 1 on failure
fuzz_one() {
  local t=$1 log="$B/fuzz_$1.log" secs=${SECONDS_PER_TARGET:-$2} maxlen=${FUZZ_MAX_LEN:-$3} rc=0
  mkdir -p "$B/corpus/$t"
  # every input that once crashed a target is replayed first (they are gtest regressions too)
  local regs
  regs=$(ls tests/fuzz/regressions/${t}_* 2> /dev/null || true)
  if [ -n "$regs" ] && ! "$B/fuzz_$t" $regs > "$B/regressions_$t.log" 2>&1; then
    echo "fuzz: $t fails a regression input"; tail -30 "$B/regressions_$t.log"; rc=1
  fi
  echo "fuzz: $t for up to $RUNS runs / $secs s"
  local t0=$SECONDS TIMEFORMAT='%U %S'
  # CPU time too: on a shared machine executions per CPU second is what the budget buys
  if ! { time "$B/fuzz_$t" -runs="$RUNS" -max_total_time="$secs" -max_len="$maxlen" \
       -artifact_prefix="$B/crashes/${t}_" -print_final_stats=1 \
       "$B/corpus/$t" "tests/fuzz/corpus/$t" > "$log" 2>&1; } 2> "$B/cpu_$t.txt"; then
    echo "fuzz: $t FAILED (see $log and $B/crashes/)"; tail -30 "$log"; rc=1
  fi
  local runs dt cpu crashes
  runs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo 0)
  dt=$((SECONDS - t0)); [ "$dt" -gt 0 ] || dt=1
  cpu=$(awk '{ c = $1 + $2; print (c > 0.01 ? c : 0.01) }' "$B/cpu_$t.txt" 2> /dev/null || echo 0.01)
  crashes=$(ls "$B/crashes" | grep -c "^${t}_" || true)
  local per_cpu
  per_cpu=$(awk -v r="$runs" -v c="$cpu" 'BEGIN { printf "%d", r / c }')
  echo "fuzz: $t: $runs executions in $dt s ($((runs / dt))/s; $cpu CPU s, $per_cpu/CPU s), $crashes crash files"
  echo "$t,$runs,$dt,$((runs / dt)),$cpu,$per_cpu,$crashes" >> "$B/fuzz_summary.csv"
  return $rc
}

echo "target,executions,seconds,exec_per_s,cpu_s,exec_per_cpu_s,crash_files" > "$B/fuzz_summary.csv"
# a work queue of LANES workers: the targets in the order given (longest first), each worker
# taking the next one when its last is done, so both cores stay busy until the end
export -f fuzz_one
export B RUNS SECONDS_PER_TARGET FUZZ_MAX_LEN
status=0
for t in $TARGETS; do echo "$t ${BUDGET[$t]:-60} ${MAXLEN[$t]:-512}"; done |
  xargs -P "$LANES" -L 1 bash -c 'fuzz_one "$@"' _ || status=1
column -s, -t < "$B/fuzz_summary.csv" || cat "$B/fuzz_summary.csv"
# report a target that stayed below RUNS executions in its time cap (not a failure: a loaded
# machine buys fewer executions; crashes and sanitizer reports are the failures)
awk -F, -v r="$RUNS" 'NR > 1 && $2 < r { printf "fuzz: %s reached %d of %d executions in its cap\n", $1, $2, r }' \
  "$B/fuzz_summary.csv"
exit $status
