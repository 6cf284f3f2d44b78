#!/bin/bash
# Real-time mode end to end: `vhmmt follower` (simulated robot, 1 kHz on the wall clock) and
# `vhmmt expert` (circle goals) as two processes over udpm (ttl=0) with `vhmmt netem` (100 ms each
# way) between them, inside a private network namespace. Checks: every goal accepted and applied,
# states arrive and validate, the goal -> state round trip is 2 x 100 ms (+ control/state periods).
set -euo pipefail
BIN=$(cd "${1:?build/bin directory}" && pwd)
SELF=$(cd "$(dirname "$0")" && pwd)/$(basename "$0")
if [ -z "${VHMMT_NETNS:-}" ]; then
  export VHMMT_NETNS=1
  exec unshare -n sh -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo; exec bash "$0" "$1"' "$SELF" "$BIN"
fi
[ "$(ip -o link show | wc -l)" -eq 1 ] || { echo "FAIL: not in a private network namespace"; exit 1; }

V="$BIN/vhmmt"
A='udpm://239.255.76.67:7667?ttl=0'
F='udpm://239.255.76.68:7668?ttl=0'
W=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$W"' EXIT

"$V" netem --from "$A" --to "$F" --delay-ms 100 --ready-file "$W/n.ready" > "$W/netem.out" 2>&1 &
npid=$!
"$V" follower --scenario scenarios/demo.yaml --url "$F" --out "$W/follower" --expected-delay-ms 100 \
     --ready-file "$W/f.ready" > "$W/follower.out" 2>&1 &
fpid=$!
for _ in $(seq 1 1200); do [ -e "$W/f.ready" ] && [ -e "$W/n.ready" ] && break; sleep 0.05; done
[ -e "$W/f.ready" ] || { echo "FAIL: follower did not start"; cat "$W/follower.out"; exit 1; }
"$V" expert --url "$A" --duration-s 4 --expected-delay-ms 100 --radius-m 0.01 --json "$W/expert.json" \
     --wait-state-s 20 || true
kill -TERM $fpid; wait $fpid || true
kill -TERM $npid; wait $npid || true
cat "$W/follower.out" "$W/netem.out" "$W/expert.json"

python3 - "$W/expert.json" "$W/follower.out" <<'PY'
import json, re, sys
e = json.load(open(sys.argv[1]))
f = open(sys.argv[2]).read()
fails = []
if e["goals_sent"] < 300: fails.append("too few goals sent: %d" % e["goals_sent"])
if e["last_acked"] != e["goals_sent"] - 1: fails.append("last goal not acknowledged: %d of %d" % (e["last_acked"], e["goals_sent"]))
if e["states"] < 1000: fails.append("too few states: %d" % e["states"])
if e["state_rejected"] != 0: fails.append("states rejected: %d" % e["state_rejected"])
if e["goals_rejected_at_follower"] != 0: fails.append("goals rejected: %d" % e["goals_rejected_at_follower"])
rtt = e["rtt_ms"]["median"]
if rtt is None or not (199.0 <= rtt <= 210.0): fails.append("round trip median %s ms, expected 200-210" % rtt)
m = re.search(r"GOAL_POSE: accepted (\d+), rejected (\d+)", f)
if not m or int(m.group(1)) != e["goals_sent"] or int(m.group(2)) != 0: fails.append("follower summary: " + f.strip())
for x in fails: print("FAIL", x)
if fails: sys.exit(1)
print("ok: %d goals, %d states, round trip median %.1f ms" % (e["goals_sent"], e["states"], rtt))
PY
