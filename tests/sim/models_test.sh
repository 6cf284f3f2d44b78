#!/usr/bin/env bash
# External truth for the models: urdfdom's check_urdf accepts the robot; the generated MuJoCo
# scene survives MuJoCo's own save/reload comparison (mujoco-testxml) with a tiny difference.
# $1 = build/bin. Run from the repository root.
set -euo pipefail
bin="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
check_urdf models/panda/panda_probe.urdf > "$tmp/check.txt"
grep -q "Successfully Parsed XML" "$tmp/check.txt"
grep -q "root Link: panda_link0" "$tmp/check.txt"
# 7 revolute joints between the base and the flange, then the probe frames
for l in panda_link1 panda_link7 panda_link8 probe_link us_probe; do grep -q "$l" "$tmp/check.txt"; done
cat > "$tmp/s.yaml" <<YAML
duration_s: 0.05
models: {urdf: $PWD/models/panda/panda_probe.urdf, phantom: $PWD/models/phantom/branched_vessel.yaml}
rates: {ultrasound_hz: 0}
output: {frames: false, video: false, lcm_log: false}
goal:
  waypoints:
    - {t: 0.0, xyz: [0.0, 0.0, 0.03]}
YAML
"$bin/vhmmt" run "$tmp/s.yaml" --out "$tmp/run" -q
(cd "$tmp" && timeout 120 mujoco-testxml run/scene.xml > testxml.txt 2>&1)
cat "$tmp/testxml.txt"
diff=$(awk -F: '/Max difference/ {gsub(/ /, "", $2); print $2}' "$tmp/testxml.txt")
awk -v d="$diff" 'BEGIN { exit !(d + 0 < 1e-4) }'
echo "models: check_urdf ok, mujoco-testxml max difference $diff"
