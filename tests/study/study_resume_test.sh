#!/usr/bin/env bash
# Kill and resume: `vhmmt study` (12 cases, --jobs 2, a stand-in runner taking 0.4 s per case)
# is killed with SIGKILL mid-study, then run again with the same command. Afterwards every case
# has exactly one result, no case finished before the kill was started again, only the cases in
# flight at the kill (at most --jobs) were started twice, and results.csv equals an uninterrupted
# run. Then SIGTERM: the study stops its cases, records nothing half-done and exits 130.
set -euo pipefail
BIN=${1:-build/bin}
V="$BIN/vhmmt"
T=$(mktemp -d /tmp/vhmmt_study_resume.XXXXXX)
PID=""
cleanup() { [ -n "$PID" ] && kill -9 "$PID" 2>/dev/null; rm -rf "$T"; }
trap cleanup EXIT
F="$PWD/tests/study/data/fake_run.sh"
fail() { echo "FAIL: $*" >&2; exit 1; }
sed -e 's/count: 3/count: 6/' -e "s|base: demo_1s.yaml|base: $PWD/tests/study/data/demo_1s.yaml|" tests/study/data/mini.yaml > "$T/s.yaml"
export FAKE_RUN_SLEEP=0.4
ARGS=(study "$T/s.yaml" --jobs 2 --runner "$F" --no-plot --no-validate -q)
run() { "$V" "${ARGS[@]}" --out "$1"; }

FAKE_RUN_LOG="$T/log" "$V" "${ARGS[@]}" --out "$T/out" & PID=$!  # PID of vhmmt itself
for _ in $(seq 1 300); do
  [ "$(ls "$T/out/results" 2>/dev/null | grep -c '\.json$')" -ge 4 ] && break
  sleep 0.05
done
kill -9 "$PID"; wait "$PID" 2>/dev/null || true; PID=""
sleep 0.6  # the killed study's cases get SIGTERM (PR_SET_PDEATHSIG)
ls "$T/out/results" | grep -v '\.json$' && fail "a partial result file was left behind"
done_before=$(ls "$T/out/results" | sed 's/\.json$//' | sort)
n_before=$(echo "$done_before" | wc -l)
[ "$n_before" -ge 4 ] && [ "$n_before" -lt 12 ] || fail "kill came too late or too early ($n_before results)"
stamps_before=$(cd "$T/out/results" && stat -c '%n %i %Y' *.json | sort)

FAKE_RUN_LOG="$T/log" run "$T/out"
[ "$(ls "$T/out/results" | wc -l)" = 12 ] || fail "expected 12 results after the resume"
[ "$(grep -c ',ok,' "$T/out/results.csv")" = 12 ] || fail "expected 12 ok cases"
for id in $done_before; do
  [ "$(grep -c "start $id" "$T/log")" = 1 ] || fail "case $id finished before the kill but was started again"
done
[ "$(cd "$T/out/results" && stat -c '%n %i %Y' $(echo "$done_before" | sed 's/$/.json/') | sort)" = "$stamps_before" ] \
  || fail "a result written before the kill was rewritten"
twice=$(sort "$T/log" | uniq -c | awk '$1 > 1' | wc -l)
[ "$(sort "$T/log" | uniq -c | awk '$1 > 2' | wc -l)" = 0 ] || fail "a case was started more than twice"
[ "$twice" -le 2 ] || fail "$twice cases started twice (more than the 2 in flight)"
[ "$(wc -l < "$T/log")" = $((12 + twice)) ] || fail "start count"
FAKE_RUN_SLEEP=0 run "$T/clean"
cmp "$T/out/results.csv" "$T/clean/results.csv" || fail "resumed results differ from an uninterrupted run"

# SIGTERM: graceful stop, exit 130, nothing half-done recorded, then resume completes
"$V" "${ARGS[@]}" --out "$T/term" & PID=$!
for _ in $(seq 1 300); do
  [ "$(ls "$T/term/results" 2>/dev/null | wc -l)" -ge 2 ] && break
  sleep 0.05
done
kill -TERM "$PID"
set +e; wait "$PID"; rc=$?; set -e; PID=""
[ "$rc" = 130 ] || fail "SIGTERM should give exit code 130, got $rc"
[ -z "$(ls "$T/term/runs" | grep '\.tmp$')" ] || fail "SIGTERM left a case folder in flight"
run "$T/term"
cmp "$T/term/results.csv" "$T/clean/results.csv" || fail "resume after SIGTERM differs"
echo "study_resume_test: ok"
