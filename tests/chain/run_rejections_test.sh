#!/usr/bin/env bash
# A scripted run whose goals the follower's motion guard rejected does not look like success:
# `vhmmt run` prints a WARNING naming the count (also with --quiet), summary.json has it in
# safety.goals_rejected, and the exit code stays 0 (the README's table has no code for it). A run
# without rejections prints no warning. $1 = build/bin. Run from the repository root.
set -euo pipefail
bin="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scenario() {  # $1: the path's depth below the phantom's top (m)
  cat <<YAML
duration_s: 2.0
models: {urdf: $PWD/models/panda/panda_probe.urdf, phantom: $PWD/models/phantom/branched_vessel.yaml}
rates: {ultrasound_hz: 0, rgbd_hz: 0, video_hz: 0}
output: {frames: false, video: false, lcm_log: false, state_csv: false}
controller: {type: cartesian_impedance}
safety: {force_limit_n: 10}
goal:
  waypoints:
    - {t: 0.0, xyz: [0.0, 0.0, 0.01]}
    - {t: 1.0, xyz: [0.0, 0.0, -$1]}
YAML
}
# 10 N at 300 N/m on the 6000 N/m gel: the guard allows 10/300 + 10/6000 = 35 mm below the top
scenario 0.05 > "$tmp/deep.yaml"
"$bin/vhmmt" run "$tmp/deep.yaml" --out "$tmp/deep" -q 2> "$tmp/deep.err"
grep "WARNING: the follower rejected" "$tmp/deep.err"
grep -q "motion guard [1-9]" "$tmp/deep.err"
python3 -c "import json,sys; s=json.load(open('$tmp/deep/summary.json'))['safety']; \
sys.exit(0 if s['goals_rejected'] > 0 and s['goals_rejected'] == s['rejected_guard'] else 1)"
scenario 0.03 > "$tmp/ok.yaml"
"$bin/vhmmt" run "$tmp/ok.yaml" --out "$tmp/ok" -q 2> "$tmp/ok.err"
if grep -q WARNING "$tmp/ok.err"; then cat "$tmp/ok.err"; exit 1; fi
python3 -c "import json,sys; sys.exit(json.load(open('$tmp/ok/summary.json'))['safety']['goals_rejected'])"
echo "run rejections: warned for the 5 cm path, silent for the 3 cm one"
