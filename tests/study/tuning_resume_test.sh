#!/usr/bin/env bash
# vhmmt tune on the study runner with a deterministic stand-in for `vhmmt run`
# (tests/study/data/fake_run.sh): a 2 x 2 grid x 2 seeds sweep runs 8 cases; after deleting one
# result a rerun runs only that case and rewrites identical tables; a rerun with nothing left
# runs nothing; --jobs 1 gives the same tables; a sweep killed with SIGKILL resumes without
# running a finished case again; a failing case is recorded (exit 1); bad input exits 2 naming
# the file, key and value.
set -euo pipefail
BIN=${1:-build/bin}
V="$BIN/vhmmt"
T=$(mktemp -d /tmp/vhmmt_tune_resume.XXXXXX)
PID=""
cleanup() { [ -n "$PID" ] && kill -9 "$PID" 2>/dev/null; rm -rf "$T"; }
trap cleanup EXIT
F="$PWD/tests/study/data/fake_run.sh"
fail() { echo "FAIL: $*" >&2; exit 1; }

"$V" tune --help | grep -q -- "--jobs" || fail "--help lacks --jobs"
"$V" tune --help | grep -q "table.csv" || fail "--help does not name table.csv"

cat > "$T/sweep.yaml" <<EOF
base: $PWD/tests/study/data/demo_1s.yaml
grid:
  - {key: controller.otg_limit_scale, values: [0.5, 1.0]}
  - {key: safety.force_limit_n, values: [20, 30]}
seeds: [1, 2]
metrics:
  - {name: rms, path: tracking_rms_m}
  - {name: err, path: final_error_m}
  - {name: t_total, path: task.time_total_s}
EOF
ARGS=(tune "$T/sweep.yaml" --runner "$F" --no-plot -q)

FAKE_RUN_LOG="$T/log1" "$V" "${ARGS[@]}" --out "$T/out" --jobs 2
[ "$(wc -l < "$T/log1")" = 8 ] || fail "expected 8 case starts, got $(wc -l < "$T/log1")"
[ "$(ls "$T/out/results" | grep -c '\.json$')" = 8 ] || fail "expected 8 results"
[ "$(wc -l < "$T/out/table.csv")" = 5 ] || fail "table.csv: header + 4 points expected"
awk -F, 'NR > 1 && $0 !~ /,2,2,0,0,0,/ { bad = 1 } END { exit bad }' "$T/out/table.csv" \
  || fail "every point should have cases=2 ok=2 and nothing else: $(cat "$T/out/table.csv")"
cp "$T/out/table.csv" "$T/table1.csv"
cp "$T/out/results.csv" "$T/results1.csv"

# delete one result: only that case runs again, the tables are unchanged
victim=$("$V" tune "$T/sweep.yaml" --list | awk '$1 == 5 { print $2 }')
[ -n "$victim" ] || fail "--list gave no case 5"
rm "$T/out/results/$victim.json"
FAKE_RUN_LOG="$T/log2" "$V" "${ARGS[@]}" --out "$T/out" --jobs 2
[ "$(cat "$T/log2")" = "start $victim" ] || fail "the rerun should start only $victim, log: $(cat "$T/log2")"
cmp "$T/out/table.csv" "$T/table1.csv" || fail "table.csv changed after the resume"
cmp "$T/out/results.csv" "$T/results1.csv" || fail "results.csv changed after the resume"
FAKE_RUN_LOG="$T/log3" "$V" "${ARGS[@]}" --out "$T/out" --jobs 2
[ ! -s "$T/log3" ] || fail "a finished sweep ran cases again: $(cat "$T/log3")"

# results do not depend on --jobs
"$V" "${ARGS[@]}" --out "$T/j1" --jobs 1
cmp "$T/j1/table.csv" "$T/table1.csv" || fail "--jobs 1 gives another table"

# SIGKILL mid-sweep, then the same command: no finished case runs again
FAKE_RUN_SLEEP=0.3 FAKE_RUN_LOG="$T/klog" "$V" "${ARGS[@]}" --out "$T/kill" --jobs 2 & PID=$!
for _ in $(seq 1 200); do
  [ "$(ls "$T/kill/results" 2>/dev/null | grep -c '\.json$')" -ge 2 ] && break
  sleep 0.05
done
kill -9 "$PID"; wait "$PID" 2>/dev/null || true; PID=""
sleep 0.5  # the killed sweep's cases get SIGTERM (PR_SET_PDEATHSIG)
done_before=$(ls "$T/kill/results" | grep '\.json$' | sed 's/\.json$//')
n_before=$(echo "$done_before" | wc -l)
[ "$n_before" -ge 2 ] && [ "$n_before" -lt 8 ] || fail "kill came too late or too early ($n_before results)"
: > "$T/klog"
FAKE_RUN_LOG="$T/klog" "$V" "${ARGS[@]}" --out "$T/kill" --jobs 2
for id in $done_before; do grep -q "start $id" "$T/klog" && fail "case $id finished before the kill but ran again"; done
[ "$(wc -l < "$T/klog")" = $((8 - n_before)) ] || fail "the resume should run the $((8 - n_before)) unfinished cases"
cmp "$T/kill/table.csv" "$T/table1.csv" || fail "resumed table differs from an uninterrupted run"

# a failing case is recorded and the sweep exits 1 (the stand-in fails on duration_s: -1)
sed 's/^seeds: \[1, 2\]$/seeds: [1]\nvariants:\n  - {name: good}\n  - {name: bad, set: {duration_s: -1}}/' "$T/sweep.yaml" > "$T/failing.yaml"
set +e
"$V" tune "$T/failing.yaml" --runner "$F" --no-plot -q --no-validate --out "$T/failing"; rc=$?
set -e
[ "$rc" = 1 ] || fail "a failed case should give exit 1, got $rc"
[ "$(grep -c ',failed,' "$T/failing/results.csv")" = 4 ] || fail "the 4 'bad' cases should be failed"
[ "$(grep -c ',ok,' "$T/failing/results.csv")" = 4 ] || fail "the 4 'good' cases should be ok"

# bad input: exit 2 naming file, key and value
expect2() {  # expect2 FILE PART...
  local f=$1; shift
  set +e
  "$V" tune "$f" --runner "$F" --no-plot -q --out "$T/bad" 2> "$T/err"; local rc=$?
  set -e
  [ "$rc" = 2 ] || fail "$f: expected exit 2, got $rc: $(cat "$T/err")"
  for p in "$@"; do grep -qF -- "$p" "$T/err" || fail "$f: error lacks '$p': $(cat "$T/err")"; done
}
expect2 "$T/no_such_sweep.yaml" no_such_sweep.yaml
sed 's/seeds: \[1, 2\]/seeds: [1, -4]/' "$T/sweep.yaml" > "$T/bad_seed.yaml"
expect2 "$T/bad_seed.yaml" bad_seed.yaml seeds "'-4'"
sed 's/^seeds: \[1, 2\]$/variants:\n  - {name: typo, set: {controller.K_pp: [1]}}/' "$T/sweep.yaml" > "$T/bad_key.yaml"
expect2 "$T/bad_key.yaml" bad_key.yaml "point 'typo__otg_limit_scale_0.5__force_limit_n_20'" controller.K_pp
sed 's/values: \[20, 30\]/values: [20, 5000]/' "$T/sweep.yaml" > "$T/bad_value.yaml"
expect2 "$T/bad_value.yaml" bad_value.yaml safety.force_limit_n 5000
echo "tuning resume test: ok"
