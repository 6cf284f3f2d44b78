#!/usr/bin/env bash
# tools/perf_check.py on synthetic Google Benchmark output (no timing here): hot paths at the
# committed ratios pass, 1.4x everywhere (noise) passes, one path 2x slower fails and is named,
# the reference getting slower moves every ratio down (passes), --update rewrites the ratios.
set -euo pipefail
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cp bench/perf_ratios.json "$T/ratios.json"

fake() {  # fake DIR FACTOR SLOW_PATH REF_US: every path at committed ratio x FACTOR, SLOW_PATH x 2
  python3 - "$T/ratios.json" "$1" "$2" "$3" "$4" <<'PY'
import json, os, sys
cfg = json.load(open(sys.argv[1])); out, factor, slow, ref_us = sys.argv[2], float(sys.argv[3]), sys.argv[4], float(sys.argv[5])
os.makedirs(out, exist_ok=True)
files = {}
def add(binary, name, us):
    # three repetitions; the minimum counts
    for k in range(3):
        files.setdefault(binary, []).append({"name": name, "run_name": name, "run_type": "iteration",
                                             "cpu_time": us * 1000 * (1 + 0.1 * k), "time_unit": "ns"})
add(cfg["reference"]["binary"], cfg["reference"]["benchmark"], ref_us)
for p in cfg["paths"]:
    f = factor * (2.0 if p["benchmark"] == slow else 1.0)
    add(p["binary"], p["benchmark"], p["ratio"] * 1.0 * f)  # ratios were taken with a 1 us reference
for b, v in files.items():
    json.dump({"benchmarks": v}, open(os.path.join(out, b + ".json"), "w"))
PY
}
PC="python3 tools/perf_check.py --ratios $T/ratios.json"

fake "$T/same" 1.0 none 1.0
$PC --from-json "$T/same" > "$T/same.txt"
grep -q "0 of 9 hot paths slower" "$T/same.txt"

fake "$T/noise" 1.4 none 1.0
$PC --from-json "$T/noise" > /dev/null

fake "$T/slow" 1.0 BM_UltrasoundTransverse/256/384/0 1.0
rc=0; $PC --from-json "$T/slow" > "$T/slow.txt" || rc=$?
[ "$rc" = 1 ]
grep -q "BM_UltrasoundTransverse/256/384/0 .* NO" "$T/slow.txt"
grep -q "1 of 9 hot paths slower" "$T/slow.txt"

# a slower machine (reference 2x, every path 2x): ratios unchanged, passes
fake "$T/machine" 2.0 none 2.0
$PC --from-json "$T/machine" > /dev/null

# --update takes the measured ratios (the slow path's ratio doubles)
$PC --from-json "$T/slow" --update > /dev/null
python3 - "$T/ratios.json" bench/perf_ratios.json <<'PY'
import json, sys
new, old = (json.load(open(p)) for p in sys.argv[1:3])
for a, b in zip(new["paths"], old["paths"]):
    want = b["ratio"] * (2.0 if a["benchmark"] == "BM_UltrasoundTransverse/256/384/0" else 1.0)
    assert abs(a["ratio"] - want) <= 1e-3 * want, (a, want)
PY
echo "perf_check_test: ok"
