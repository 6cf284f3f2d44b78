#!/usr/bin/env bash
# vhmmt study end to end on a real small study (tests/study/data/mini.yaml: 3 subjects x 2
# conditions of a 1 s lockstep demo, each case a `vhmmt run` process): every case ok, results,
# tables and one HTML page with the plots embedded; running the same command again resumes. The
# cases run in forked children of the study (no exec) give the same results as when each is a
# `vhmmt run` process (--runner).
set -euo pipefail
BIN=${1:-build/bin}
V="$BIN/vhmmt"
T=$(mktemp -d /tmp/vhmmt_study_real.XXXXXX)
trap 'rm -rf "$T"' EXIT
S=tests/study/data/mini.yaml
fail() { echo "FAIL: $*" >&2; exit 1; }

"$V" study "$S" --out "$T/real" --jobs 2 -q
[ "$(grep -c ',ok,' "$T/real/results.csv")" = 6 ] || fail "expected 6 ok cases"
grep -q 'data:image/png;base64,' "$T/real/report.html" || fail "report.html has no embedded plot"
[ -s "$T/real/report/boxplots.png" ] && [ -s "$T/real/report/vs_x.png" ] || fail "plots missing"
grep -q "fast_vs_slow" "$T/real/report/table_comparisons.md" || fail "comparison table"
out=$("$V" study "$S" --out "$T/real" --jobs 2 --no-plot 2>&1)
echo "$out" | grep -q "0 run, 6 resumed" || fail "rerun did not resume: $out"

grep -q "\"mini_s01_r1_slow\"" "$T/real/runs/$(sed -n 2p "$T/real/results.csv" | cut -d, -f2)/summary.json" || fail "run folder"

"$V" study "$S" --out "$T/exec" --jobs 2 --runner "$(cd "$BIN" && pwd)/vhmmt" --no-plot -q
cmp "$T/real/results.csv" "$T/exec/results.csv" || fail "cases run in process and as vhmmt run processes differ"
echo "study_real_test: ok"
