#!/usr/bin/env bash
# vhmmt check refuses bad input with exit 2 before running anything (invalid YAML, unknown keys
# in golden.json, a case scenario or --set, an --out over the committed cases), --update exits 1
# naming a metric it could not measure, and SIGINT, Ctrl-C and SIGTERM stop it (exit 130,
# running cases stopped, nothing recorded); killed, it takes its case processes with it.
set -euo pipefail
BIN=$(cd "${1:-build/bin}" && pwd)
SRC=$(pwd)
T=$(mktemp -d)
PID=""
cleanup() { [ -n "$PID" ] && kill -9 "$PID" 2>/dev/null; rm -rf "$T"; }
trap cleanup EXIT
cd "$T"  # the check's phase cache and outputs stay here
fail() { echo "check_cli_test: $*"; exit 1; }
check() { "$BIN/vhmmt" check "$@" --cache "$T/cache" -q; }
GH="$SRC/scenarios/regression/gravity_hold"
newcase() {  # newcase SUITE/NAME: a copy of gravity_hold
  mkdir -p "$(dirname "$1")" && cp -r "$GH" "$1"
}
expect_rc() {  # expect_rc RC NEEDLE CMD...: exit code RC and NEEDLE in stderr
  local want=$1 needle=$2 rc=0; shift 2
  "$@" > "$T/out" 2> "$T/err" || rc=$?
  [ "$rc" = "$want" ] || fail "$*: exit $rc, expected $want ($(tail -2 "$T/err"))"
  grep -qF -- "$needle" "$T/err" || fail "$*: stderr lacks '$needle': $(cat "$T/err")"
}

# not valid YAML, next to a valid case: exit 2 naming the file (was SIGABRT)
newcase mixed/a; newcase mixed/gh
printf 'name: gh\nduration_s: 3.0\nfoo: [1,\n' > mixed/gh/scenario.yaml
expect_rc 2 "mixed/gh/scenario.yaml: not valid YAML" check mixed --out o/mixed
# an --out that names a file: exit 2 before any work, for every command with an output folder
touch afile
for cmd in "check mixed" "run $SRC/scenarios/demo.yaml" "probe stiffness_curve $SRC/scenarios/regression/stiffness_curve/scenario.yaml" \
           "follower --scenario $SRC/scenarios/demo.yaml --url memq://" "expert --scenario $SRC/scenarios/teleop_demo.yaml --url memq://"; do
  # shellcheck disable=SC2086
  expect_rc 2 "afile: --out names a file, not a folder" "$BIN/vhmmt" $cmd --out afile
done
[ ! -e o/mixed/a/run ] || fail "a case ran although another case's scenario is bad"

# unknown top-level key in golden.json
newcase unk/gh
sed -i 's/"description"/"descriptoin"/' unk/gh/golden.json
expect_rc 2 "golden.json: key 'descriptoin': unknown key" check unk --out o/unk

# unknown key in a case scenario, or from --set: exit 2 naming file and key, nothing run
newcase skey/gh; echo "bogus_key: 1" >> skey/gh/scenario.yaml
expect_rc 2 "skey/gh/scenario.yaml: key 'bogus_key': unknown key" check skey --out o/skey
expect_rc 2 "with --set foo=1: key 'foo': unknown key" check "$SRC/scenarios/regression" --only gravity_hold \
  --set foo=1 --out o/set
[ ! -e o/set/gravity_hold/run ] || fail "--set foo=1 ran a case"

# --out equal to or inside ROOT is refused and the case files stay as committed
newcase reg/gravity_hold
for out in reg reg/ reg/sub ./reg/gravity_hold/..; do
  expect_rc 2 "option --out $out: overlaps the regression cases" check reg --out "$out"
done
diff -r reg/gravity_hold "$GH" > /dev/null || fail "a refused --out changed the case files"
check reg --out o/reg > /dev/null
head -1 o/reg/gravity_hold/scenario.yaml | grep -q "^# a copy of reg/gravity_hold/scenario.yaml" \
  || fail "copy header: $(head -1 o/reg/gravity_hold/scenario.yaml)"
check reg --out o/reg2 --set seed=2 > /dev/null
head -1 o/reg2/gravity_hold/scenario.yaml | grep -qF "with --set seed=2" || fail "copy header lacks the --set"

# --update with a metric path that is not in summary.json: a warning naming it, exit 1
newcase upd/gh
sed -i 's/"path": "tracking_max_m"/"path": "no.such.path"/' upd/gh/golden.json
grep -q no.such.path upd/gh/golden.json
expect_rc 1 "gh/tracking_max_m (path 'no.such.path')" check upd --update --out o/upd

# the help says where the phase cache goes and how to move it
"$BIN/vhmmt" check --help | grep -q -- "--cache" || fail "--help lacks --cache"
"$BIN/vhmmt" check --help | grep -q "\.vhmmt-cache" || fail "--help does not name .vhmmt-cache"

# signals: four 300 s cases, two at a time
for n in a b c d; do newcase long/$n; sed -i 's/duration_s: 3.0/duration_s: 300.0/' long/$n/scenario.yaml; done
cases_of() { ps -eo args | grep -F -- "$T/$1/" | grep -v grep || true; }
started() {  # waits until both first cases run
  for _ in $(seq 100); do [ "$(cases_of "$1" | grep -c " run -q ")" = 2 ] && return 0; sleep 0.1; done
  fail "$1: the cases did not start"
}
after_stop() {  # after_stop NAME RC: exit 130, no case process, nothing recorded
  [ "$2" = 130 ] || fail "$1: exit $2, expected 130"
  sleep 0.3
  [ -z "$(cases_of "$1")" ] || fail "$1: case processes left: $(cases_of "$1")"
  [ ! -e "$T/$1/check.json" ] || fail "$1: check.json written"
  ! ls -d "$T/$1"/*/run 2> /dev/null || fail "$1: a stopped case left its run folder"
  grep -q "interrupted" "$T/$1.err" || fail "$1: no message"
}
for sig in INT TERM; do
  mkdir -p "$T/$sig" && echo '{}' > "$T/$sig/check.json"  # an earlier check's result is not left behind
  "$BIN/vhmmt" check long --out "$T/$sig" --cache "$T/cache" -q 2> "$T/$sig.err" & PID=$!
  started "$sig"
  cases_of "$sig" | grep -qF -- "--cache $T/cache" || fail "--cache is not passed to vhmmt run"
  kill -"$sig" "$PID"; rc=0; wait "$PID" || rc=$?; PID=""
  after_stop "$sig" "$rc"
done
# Ctrl-C: SIGINT to the whole process group, with SIGINT at its default
python3 - "$BIN/vhmmt" "$T" > "$T/ctrlc.rc" 2> "$T/ctrlc.err" <<'PY' &
import os, signal, subprocess, sys, time
p = subprocess.Popen([sys.argv[1], "check", "long", "--out", sys.argv[2] + "/ctrlc", "--cache", sys.argv[2] + "/cache", "-q"],
                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), start_new_session=True)
time.sleep(2); os.killpg(p.pid, signal.SIGINT); print(p.wait())
PY
wait $!
after_stop ctrlc "$(cat "$T/ctrlc.rc")"
# SIGKILL: the case processes die with the check (PR_SET_PDEATHSIG)
"$BIN/vhmmt" check long --out "$T/kill" --cache "$T/cache" -q 2> /dev/null & PID=$!
started kill
kill -KILL "$PID"; wait "$PID" 2> /dev/null || true; PID=""
sleep 0.5
[ -z "$(cases_of kill)" ] || fail "SIGKILL: orphaned case processes: $(cases_of kill)"
echo "check_cli_test: ok"
