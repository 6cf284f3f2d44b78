#!/bin/bash
# vhmmt netem / linkprobe / lcmlog command lines: help documents the options, bad settings are
# refused with exit code 2, a run prints its stats line. memq:// only (no network).
set -euo pipefail
V="${1:?build/bin directory}/vhmmt"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

help=$("$V" netem --help)
for opt in --from --to --delay-ms --delay-ms-e2f --delay-ms-f2e --jitter-ms --loss --burst --bandwidth-kbps \
           --reorder --seed --channels --stats-period-s --config --outage-rate-hz --outage-min-s \
           --outage-max-s --spike-rate-hz --spike-duration-s --spike-delay-ms; do
  grep -q -- "$opt" <<<"$help" || fail "netem --help lacks $opt"
done
"$V" linkprobe --help | grep -q send || fail "linkprobe --help"
"$V" lcmlog --help | grep -q record || fail "lcmlog --help"

set +e
"$V" netem --from memq:// --to memq:// --loss 1.5 --duration-s 0.05 > /dev/null 2>&1; rc=$?
[ $rc -eq 2 ] || fail "loss 1.5 accepted (rc $rc)"
printf 'link:\n  delay_ms: 20\n  dealy_ms: 3\n' > "$W/bad.yaml"
"$V" netem --from memq:// --to memq:// --config "$W/bad.yaml" --duration-s 0.05 > /dev/null 2> "$W/err"; rc=$?
[ $rc -eq 2 ] || fail "misspelt key accepted (rc $rc)"
grep -q "link.dealy_ms" "$W/err" || fail "error does not name the key: $(cat "$W/err")"
"$V" netem --from memq:// --to memq:// --channels '(' --duration-s 0.05 > /dev/null 2>&1; rc=$?
[ $rc -eq 2 ] || fail "bad regex accepted (rc $rc)"
"$V" netem --from memq:// --to memq:// --outage-min-s 2 --outage-max-s 1 --duration-s 0.05 > /dev/null 2>&1; rc=$?
[ $rc -eq 2 ] || fail "outage min > max accepted (rc $rc)"
# lcmlog info on a log whose last event is cut short (an interrupted writer)
ev() {  # one lcm-logger event: sync, eventnum, utime, channel length, data length, channel, data
  printf '\xed\xa1\xda\x01\x00\x00\x00\x00\x00\x00\x00\x0'"$1"'\x00\x00\x00\x00\x00\x00\x03\xe8'
  printf '\x00\x00\x00\x02\x00\x00\x00\x04CHdata'
}
{ ev 0; ev 1; ev 2; } > "$W/full.lcm"
head -c -3 "$W/full.lcm" > "$W/cut.lcm"
"$V" lcmlog info "$W/full.lcm" > "$W/info" 2>&1 || fail "lcmlog info on a good log: $(cat "$W/info")"
grep -q "total 3 events" "$W/info" || fail "lcmlog info miscounts: $(cat "$W/info")"
grep -q "truncated" "$W/info" && fail "a complete log reported truncated"
"$V" lcmlog info "$W/cut.lcm" > "$W/info" 2>&1 || fail "lcmlog info on a cut log failed"
grep -q "total 2 events" "$W/info" || fail "cut log miscounted: $(cat "$W/info")"
grep -q "^truncated: 31 bytes after the last complete event" "$W/info" || fail "no truncation report: $(cat "$W/info")"
set -e

printf 'name: x\nlink:\n  delay_ms: 20\n  f2e:\n    delay_ms: 30\n    loss: 0.1\n' > "$W/ok.yaml"
"$V" netem --from memq:// --to memq:// --config "$W/ok.yaml" --delay-ms-e2f 25 --duration-s 0.1 > "$W/out" 2> "$W/err"
grep -q "^netem: .*e2f: received 0" "$W/out" || fail "no stats line: $(cat "$W/out")"
grep -q "e2f .*delay 25 ms" "$W/err" || fail "e2f override not applied: $(cat "$W/err")"
grep -q "f2e .*delay 30 ms, loss 10 %" "$W/err" || fail "f2e config not applied: $(cat "$W/err")"
"$V" netem --from memq:// --to memq:// --outage-rate-hz 0.5 --spike-rate-hz 1 --spike-delay-ms 300 \
  --duration-s 0.1 > "$W/out" 2> "$W/err"
grep -q "outages 0.5/s" "$W/err" || fail "outages not applied: $(cat "$W/err")"
grep -q "delay spikes 1/s of +300 ms" "$W/err" || fail "spikes not applied: $(cat "$W/err")"
# random bytes are not a log; an unknown command and a usage error are bad input (exit 2)
head -c 4096 /dev/urandom > "$W/garbage.lcm"
set +e
"$V" lcmlog info "$W/garbage.lcm" > /dev/null 2> "$W/err"; rc=$?
[ $rc -eq 2 ] || fail "lcmlog info accepted random bytes (rc $rc)"
grep -q "not an LCM event log" "$W/err" || fail "lcmlog info message: $(cat "$W/err")"
"$V" frobnicate > /dev/null 2> "$W/err"; rc=$?
[ $rc -eq 2 ] || fail "unknown command: rc $rc"
grep -q "unknown command 'frobnicate'" "$W/err" || fail "the unknown command is not named: $(cat "$W/err")"
"$V" netem --from memq:// --to memq:// --no-such-option > /dev/null 2>&1; rc=$?
[ $rc -eq 2 ] || fail "unknown option: rc $rc"
# a negative recording length or event count is bad input (it used to record until killed)
for a in "--duration-s -1" "--max-events -5"; do
  timeout 10 "$V" lcmlog record --url memq:// --out "$W/neg.lcm" $a > /dev/null 2> "$W/err"; rc=$?
  [ $rc -eq 2 ] || fail "lcmlog record $a: rc $rc"
  grep -q "not in range" "$W/err" || fail "lcmlog record $a message: $(cat "$W/err")"
done
set -e
echo "netem CLI checks passed"
