#!/usr/bin/env bash
# vhmmt check catches real physics changes: the committed goldens pass as they are; a 5 %
# phantom stiffness change and, separately, a 20 % K_p change each fail named metrics (exit 1,
# named in check.json); --update rewrites goldens and prints what changed; bad input exits 2
# naming the file and key.
set -euo pipefail
BIN=${1:-build/bin}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
CASES=stiffness_curve,press_slide,drift_ke10

"$BIN/vhmmt" check scenarios/regression --only $CASES --out "$T/base" -q > "$T/base.txt"
grep -q "0 of 3 cases failed" "$T/base.txt"

failing() {  # failing metrics of check.json as CASE/METRIC lines
  python3 -c "import json,sys; d=json.load(open(sys.argv[1]))
for c in d['cases']:
  for m in c['metrics']:
    if not m['pass']: print(c['case']+'/'+m['name'])" "$1"
}

rc=0; "$BIN/vhmmt" check scenarios/regression --only $CASES --out "$T/k" -q \
  --set phantom.contact_stiffness_n_per_m=6300 > "$T/k.txt" || rc=$?
[ "$rc" = 1 ] || { echo "stiffness +5 %: expected exit 1, got $rc"; exit 1; }
failing "$T/k/check.json" > "$T/k.fail"
grep -qx stiffness_curve/stiffness_fit_n_per_m "$T/k.fail"
grep -qx press_slide/max_indentation_m "$T/k.fail"
grep -q "stiffness_fit_n_per_m .* NO" "$T/k.txt"

rc=0; "$BIN/vhmmt" check scenarios/regression --only $CASES --out "$T/kp" -q \
  --set 'controller.K_p=[480, 480, 480, 480, 200, 120, 40]' > "$T/kp.txt" || rc=$?
[ "$rc" = 1 ] || { echo "K_p -20 %: expected exit 1, got $rc"; exit 1; }
failing "$T/kp/check.json" > "$T/kp.fail"
grep -qx stiffness_curve/force_12mm_n "$T/kp.fail"
grep -qx drift_ke10/final_drift_m "$T/kp.fail"
# the K_p change leaves the phantom's own stiffness (force / indentation) within 1.5 %
! grep -qx stiffness_curve/stiffness_fit_n_per_m "$T/kp.fail"

# --update on a copy: a golden moved by hand is put back and reported
mkdir -p "$T/suite" && cp -r scenarios/regression/stiffness_curve "$T/suite/"
python3 - "$T/suite/stiffness_curve/golden.json" <<'PY'
import json, sys
g = json.load(open(sys.argv[1])); g['metrics'][0]['golden'] = 1.0; json.dump(g, open(sys.argv[1], 'w'))
PY
rc=0; "$BIN/vhmmt" check "$T/suite" --out "$T/u0" -q > /dev/null || rc=$?
[ "$rc" = 1 ]
"$BIN/vhmmt" check "$T/suite" --out "$T/u1" -q --update > "$T/u1.txt"
grep -q "updated stiffness_curve/stiffness_fit_n_per_m: 1 -> " "$T/u1.txt"
"$BIN/vhmmt" check "$T/suite" --out "$T/u2" -q > /dev/null

# bad input: exit 2 naming the file and key
rc=0; "$BIN/vhmmt" check scenarios/regression --only nosuchcase --out "$T/e" -q 2> "$T/e1" || rc=$?
[ "$rc" = 2 ] && grep -q "nosuchcase" "$T/e1"
rc=0; "$BIN/vhmmt" check scenarios/regression --set novalue --out "$T/e" -q 2> "$T/e2" || rc=$?
[ "$rc" = 2 ] && grep -q "KEY=VALUE" "$T/e2"
python3 - "$T/suite/stiffness_curve/golden.json" <<'PY'
import json, sys
g = json.load(open(sys.argv[1])); g['metrics'][1]['rel_tol'] = 'x'; json.dump(g, open(sys.argv[1], 'w'))
PY
rc=0; "$BIN/vhmmt" check "$T/suite" --out "$T/e" -q 2> "$T/e3" || rc=$?
[ "$rc" = 2 ] && grep -q "golden.json: key 'metrics\[1\].rel_tol'" "$T/e3"
echo "check_slow_test: ok"
