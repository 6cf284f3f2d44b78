#!/bin/bash
# The same stations in real time: teleop_demo as three processes (vhmmt follower = FollowerStation,
# vhmmt netem with the scenario's link, vhmmt expert = ExpertStation + scripted operator) over
# udpm (ttl=0) inside a private network namespace, against the lockstep run of the same scenario
# (which also fills the shared phase cache, so all three start from one calibration and sweep).
# Tolerances (real time shares 2 cores with the rest of the suite, so the hand and the follower
# are not bit-identical to lockstep): delays measured by the receivers 0.5 s +- 20 ms; the
# operator reaches teleoperation and touches the fixture (haptic force max within 35 % of
# lockstep); the follower touches the phantom (peak contact force within 50 % of lockstep, and
# under the force limit); preview coverage within 0.2 of lockstep (lockstep averages it while the
# follower is in contact, which only the simulator knows; real time over all teleoperation frames).
set -euo pipefail
BIN=$(cd "${1:?build/bin directory}" && pwd)
SELF=$(cd "$(dirname "$0")" && pwd)/$(basename "$0")
if [ -z "${VHMMT_NETNS:-}" ]; then
  [ "$(id -u)" -eq 0 ] || { echo "SKIP: needs root for a private network namespace"; exit 77; }
  export VHMMT_NETNS=1
  exec unshare -n sh -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo; exec bash "$0" "$1"' "$SELF" "$BIN"
fi
[ "$(ip -o link show | wc -l)" -eq 1 ] || { echo "FAIL: not in a private network namespace"; exit 1; }

V="$BIN/vhmmt"
S=scenarios/teleop_demo.yaml
A='udpm://239.255.76.67:7667?ttl=0'
F='udpm://239.255.76.68:7668?ttl=0'
W=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$W"' EXIT

"$V" run "$S" --out "$W/lockstep" --cache "$W/cache" -q
"$V" netem --from "$A" --to "$F" --scenario "$S" --ready-file "$W/n.ready" > "$W/netem.out" 2>&1 &
npid=$!
"$V" follower --scenario "$S" --url "$F" --out "$W/follower" --cache "$W/cache" --ready-file "$W/f.ready" \
     > "$W/follower.out" 2>&1 &
fpid=$!
for _ in $(seq 1 2400); do [ -e "$W/f.ready" ] && [ -e "$W/n.ready" ] && break; sleep 0.05; done
[ -e "$W/f.ready" ] || { echo "FAIL: follower did not start"; cat "$W/follower.out"; exit 1; }
"$V" expert --scenario "$S" --url "$A" --out "$W/expert" --cache "$W/cache" > "$W/expert.out" 2>&1 || true
kill -TERM $fpid; wait $fpid || true
kill -TERM $npid; wait $npid || true
cat "$W/expert.out" "$W/follower.out"

python3 - "$W/lockstep/summary.json" "$W/expert/summary.json" "$W/follower/summary.json" <<'PY'
import json, sys
l, e, f = (json.load(open(p)) for p in sys.argv[1:4])
fails = []
def near(name, a, b, tol):
    if abs(a - b) > tol: fails.append("%s: %.4g vs %.4g (tol %.3g)" % (name, a, b, tol))
near("expert-measured state delay", e["link"]["delay_f2e_mean_s"], 0.5, 0.02)
near("follower-measured goal delay", f["link"]["delay_e2f_mean_s"], 0.5, 0.02)
if e["fsm_state_at_end"] != "teleoperation": fails.append("expert ended in " + e["fsm_state_at_end"])
if e["goals_sent"] < 1000: fails.append("too few goals: %d" % e["goals_sent"])
near("haptic force max", e["haptic_force_max_n"], l["haptic_force_max_n"], 0.35 * l["haptic_force_max_n"])
near("peak contact force", f["max_contact_force_n"], l["max_contact_force_n"], 0.5 * l["max_contact_force_n"])
if f["max_contact_force_n"] > 30.0: fails.append("force limit exceeded")
near("preview coverage", e["preview_coverage_mean"], l["preview_coverage_mean"], 0.2)
if f["reflex"]: fails.append("reflex: " + f["reflex"])
print("lockstep: haptic %.3f N, contact %.3f N, coverage %.3f" % (l["haptic_force_max_n"], l["max_contact_force_n"], l["preview_coverage_mean"]))
print("realtime: haptic %.3f N, contact %.3f N, coverage %.3f, delays %.4f / %.4f s" % (
    e["haptic_force_max_n"], f["max_contact_force_n"], e["preview_coverage_mean"],
    f["link"]["delay_e2f_mean_s"], e["link"]["delay_f2e_mean_s"]))
if fails:
    print("FAIL:\n  " + "\n  ".join(fails)); sys.exit(1)
print("PASS")
PY
