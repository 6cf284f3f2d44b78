#!/bin/bash
# The simulated sonographer in the full chain (lockstep: follower with MuJoCo, link, expert with
# the fixture on the camera cloud and the re-sliced preview): the paper's five-step task
# (scenarios/task_paper.yaml) under MMT 0 ms and VH-MMT 1000 ms, one subject. Each run completes
# every step in order within the task timeout, presses within the force limit, couples the probe
# (the live image is the only proof of contact the operator has), and writes operator_trace.tsv
# whose step column walks through the five steps. Same cache for both runs (one calibration/sweep).
# A third run is the paper study's subject 12 (its subject seed) under MMT 0 ms with run seed 10,
# whose live images' electronic noise (the run seed draws it) lets the subject drift onto the
# large vessel during the branch sweep (run seed 10 of 1-12 does as of 2026-12-25; 5, 9 and 10 did
# before the patient model's capture left the arm out of the camera's view, which fills the cloud
# the fixture is built from; the study's own case seed did until the run seed reached the noise):
# stopped at the sweep's end without the branch in view, the
# subject searches across the image for it (a stop with a search in the trace) and completes;
# before that retry existed this case held still until the step timed out.
set -euo pipefail
BIN=$(cd "${1:?build/bin directory}" && pwd)
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
base=scenarios/task_paper.yaml
run() {  # NAME MODE DELAY
  sed -e "s/^  mode: .*/  mode: $2/" -e "s/^  delay_s: .*/  delay_s: $3/" \
      -e 's/^output: .*/output: {frames: false, video: false, lcm_log: false}/' "$base" > "$W/$1.yaml"
  grep -q "mode: $2" "$W/$1.yaml" && grep -q "delay_s: $3" "$W/$1.yaml" || { echo "FAIL: could not set the condition"; exit 1; }
  "$BIN/vhmmt" run "$W/$1.yaml" --out "$W/$1" --cache "$W/cache" -q
}
check() {  # NAME MODE
  python3 - "$W/$1" "$2" <<'PY'
import csv, json, sys
d, mode = sys.argv[1], sys.argv[2]
s = json.load(open(d + "/summary.json"))
t = s["task"]
fail = []
if not t["completed"]: fail.append("task not completed")
ends = [x["end_s"] for x in t["steps"]]
if not all(x["success"] for x in t["steps"]): fail.append("a step failed: %s" % [x["name"] for x in t["steps"] if not x["success"]])
if any(e is None for e in ends) or ends != sorted(ends): fail.append("step ends not in order: %s" % ends)
if t["mode"] != mode.upper(): fail.append("mode %s" % t["mode"])
limit = 30.0
if not 0.5 < s["max_contact_force_n"] < limit: fail.append("peak contact %.2f N" % s["max_contact_force_n"])
if s["reflex"]: fail.append("reflex " + s["reflex"])
rows = list(csv.DictReader(open(d + "/operator_trace.tsv"), delimiter="\t"))
seen = []
for r in rows:
    if r["step"] not in seen and r["step"] not in ("-", "waiting"): seen.append(r["step"])
want = ["longitudinal_large", "sweep_large", "centre_bifurcation", "sweep_branch", "longitudinal_branch"]
if [x for x in seen if x in want][:5] != want: fail.append("trace steps %s" % seen)
print("%s: total %.1f s, steps %s, peak %.2f N, lateral RMSE %.2f px, trace rows %d"
      % (d.rsplit("/", 1)[1], ends[-1] or -1, ends, s["max_contact_force_n"], t["lateral_rmse_px"] or -1, len(rows)))
if fail:
    print("FAIL: " + "; ".join(fail)); sys.exit(1)
PY
}
drift_search() {  # NAME: a row of sweep_branch stopped at the end (conf=1) with a search (srch>0)
  python3 - "$W/$1/operator_trace.tsv" <<'PY'
import csv, re, sys
rows = [r for r in csv.DictReader(open(sys.argv[1]), delimiter="\t") if r["step"] == "sweep_branch"]
hit = [r["time_s"] for r in rows if re.search(r"conf=1 srch=[1-9]", r["state"])]
print("sweep_branch: %d rows, stopped with a search at %s" % (len(rows), hit[:3]))
sys.exit(0 if hit else 1)
PY
}
run mmt0 mmt 0.0
check mmt0 mmt
sed -e 's/^seed: .*/seed: 10\nsetup_seed: 2026/' -e 's/^  subject_seed: .*/  subject_seed: 817855141/' \
    "$W/mmt0.yaml" > "$W/drift.yaml"
grep -q "subject_seed: 817855141" "$W/drift.yaml" && grep -q "^setup_seed: 2026" "$W/drift.yaml" || { echo "FAIL: could not set the seeds"; exit 1; }
"$BIN/vhmmt" run "$W/drift.yaml" --out "$W/drift" --cache "$W/cache" -q
check drift mmt
drift_search drift || { echo "FAIL: no search at the end of the branch sweep"; exit 1; }
run vh1000 vhmmt 1.0
check vh1000 vhmmt
echo PASS
