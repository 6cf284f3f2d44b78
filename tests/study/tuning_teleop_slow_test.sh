#!/usr/bin/env bash
# A real teleop tuning sweep end to end: scenarios/teleop_demo.yaml shortened (3 s of
# teleoperation, coarse sweep volume, no images), link delay 0.1 / 0.5 s x one press depth x 2
# seeds = 4 `vhmmt run` cases with --jobs 2. Checks: exit 0; a PNG heat map per metric and the
# Pareto plot; table.csv has both points with n = 2 per metric; the measured expert-to-follower
# delay equals the configured one (independent truth); every CI brackets its mean; each case
# ran with its own seed; a second run resumes every case.
set -euo pipefail
BIN=${1:-build/bin}
V="$BIN/vhmmt"
T=$(mktemp -d /tmp/vhmmt_tune_teleop.XXXXXX)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
/usr/bin/python3 -c "import matplotlib" 2>/dev/null || { echo "python3-matplotlib missing: skipped"; exit 77; }

cat > "$T/sweep.yaml" <<EOF
name: slow_teleop
base: $PWD/scenarios/teleop_demo.yaml
set:
  output: {frames: false, video: false, lcm_log: false}
  teleop.duration_s: 3.0
  teleop.calibration_views: 8
  teleop.cloud_frames: 4
  teleop.console_png_every: 0
  teleop.sweep: {pass_duration_s: 3.0, frame_hz: 15, volume_spacing_m: 0.001}
  teleop.operator_waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 1.5, xyz: [-0.045, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 3.0, xyz: [-0.030, 0.010, 0.000], rpy: [0, 0, 1.5708]}
grid:
  - {key: teleop.delay_s, values: [0.1, 0.5]}
  - {key: teleop.press_depth_m, values: [0.01]}
seeds: [1, 2]
metrics:
  - {name: command_tracking_rms_m}
  - {name: max_contact_force_n}
  - {name: measured_delay_e2f_s}
EOF
start=$(date +%s)
"$V" tune "$T/sweep.yaml" --out "$T/out" --jobs 2 -q || fail "vhmmt tune exited $?"
echo "4 teleop cases in $(( $(date +%s) - start )) s"
for m in command_tracking_rms_m max_contact_force_n measured_delay_e2f_s; do
  [ "$(head -c 8 "$T/out/heatmap_$m.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "heatmap_$m.png is not a PNG"
done
[ "$(head -c 8 "$T/out/pareto.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "pareto.png is not a PNG"
[ "$(wc -l < "$T/out/table.csv")" = 3 ] || fail "table.csv: header + 2 points expected"
/usr/bin/python3 - "$T/out" <<'EOF' || fail "table check"
import csv, json, os, sys
d = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(d, "table.csv"))))
t = json.load(open(os.path.join(d, "table.json")))
for r in rows:
    for m in ("command_tracking_rms_m", "max_contact_force_n", "measured_delay_e2f_s"):
        assert r[m + "_n"] == "2", (r["point"], m, r[m + "_n"])
for p in t["points"]:
    delay = p["params"]["teleop.delay_s"]
    got = p["metrics"]["measured_delay_e2f_s"]["mean"]
    assert abs(got - delay) < 0.005, (p["point"], delay, got)
    for m, s in p["metrics"].items():
        assert s["ci_lo"] - 1e-12 <= s["mean"] <= s["ci_hi"] + 1e-12, (p["point"], m, s)
    assert p["ok"] == 2 and p["failed"] == 0 and p["missing"] == 0, p
cases = json.load(open(os.path.join(d, "results.json")))
assert len(cases) == 4
for c in cases:
    assert c["status"] == "ok", c
    summary = json.load(open(os.path.join(c["run_dir"], "summary.json")))
    assert summary["seed"] == c["seed"], (c["case"], summary["seed"], c["seed"])
    assert summary["teleop_duration_s"] == 3.0, summary["teleop_duration_s"]
print("table ok:", [(p["point"], round(p["metrics"]["command_tracking_rms_m"]["mean"], 5)) for p in t["points"]])
EOF
cp "$T/out/table.csv" "$T/table1.csv"
"$V" tune "$T/sweep.yaml" --out "$T/out" --jobs 2 --no-plot 2> "$T/rerun.log"
grep -q "0 run, 4 resumed" "$T/rerun.log" || fail "the rerun should resume all 4 cases: $(tail -2 "$T/rerun.log")"
cmp "$T/out/table.csv" "$T/table1.csv" || fail "the resumed table differs"
echo "tuning teleop slow test: ok"
