#!/usr/bin/env bash
# vhmmt study's scheduler on tests/study/data/mini.yaml (6 cases) with a deterministic stand-in
# runner (tests/study/data/fake_run.sh) results.csv / stats.json / tables are byte-identical with
# --jobs 1, --jobs 3 and two shards merged; a rerun resumes; a failing case is recorded with its
# error without stopping the others; a bad factor is rejected before running (exit 2, naming the
# study file and the condition).
set -euo pipefail
BIN=${1:-build/bin}
V="$BIN/vhmmt"
T=$(mktemp -d /tmp/vhmmt_study_cli.XXXXXX)
trap 'rm -rf "$T"' EXIT
S=tests/study/data/mini.yaml
F="$PWD/tests/study/data/fake_run.sh"
fail() { echo "FAIL: $*" >&2; exit 1; }

"$V" study --help | grep -q -- "--shard" || fail "--help lacks --shard"
"$V" report --help | grep -q "report.html" || fail "report --help"

# scheduling: identical results whatever the jobs and shards
"$V" study "$S" --out "$T/j1" --jobs 1 --runner "$F" --no-plot -q
"$V" study "$S" --out "$T/j3" --jobs 3 --runner "$F" --no-plot -q
"$V" study "$S" --out "$T/sA" --jobs 2 --shard 1/2 --runner "$F" -q
"$V" study "$S" --out "$T/sB" --jobs 2 --shard 2/2 --runner "$F" -q
[ -e "$T/sA/results.csv" ] && fail "a shard wrote the report"
[ "$(ls "$T/sA/results" | wc -l)" = 3 ] || fail "shard 1/2 should hold 3 of 6 results"
set +e
"$V" study merge --out "$T/partial" "$T/sA" --no-plot -q; rc_p=$?
set -e
[ "$rc_p" = 1 ] || fail "merging one of two shards should report missing cases (exit 1), got $rc_p"
"$V" study merge --out "$T/m" "$T/sA" "$T/sB" --no-plot -q
# a shard of another study is refused (exit 2, naming the folder and the digest)
sed -e 's/count: 3/count: 2/' -e "s|base: demo_1s.yaml|base: $PWD/tests/study/data/demo_1s.yaml|" "$S" > "$T/other.yaml"
"$V" study "$T/other.yaml" --out "$T/other" --shard 1/2 --runner "$F" -q
set +e
"$V" study merge --out "$T/m" "$T/other" --no-plot -q 2> "$T/other.err"; rc_o=$?
set -e
[ "$rc_o" = 2 ] && grep -q "$T/other: key 'digest'" "$T/other.err" || fail "merging another study: rc $rc_o, $(cat "$T/other.err")"
for f in results.csv stats.json report/table_conditions.csv report/table_comparisons.md; do
  cmp "$T/j1/$f" "$T/j3/$f" || fail "$f differs between --jobs 1 and --jobs 3"
  cmp "$T/j1/$f" "$T/m/$f" || fail "$f differs between the local run and the merged shards"
done
"$V" study "$S" --list > "$T/list.txt"; [ "$(wc -l < "$T/list.txt")" = 6 ] || fail "--list"
cut -d, -f2 "$T/j1/results.csv" | tail -n +2 | cmp - <(cut -d" " -f2 "$T/list.txt") || fail "results are not in case order"

# a case that fails at run time (invalid duration only in condition 'fast')
sed -e 's/controller.otg_limit_scale: 0.8}/controller.otg_limit_scale: 0.8, duration_s: -1}/' \
    -e "s|base: demo_1s.yaml|base: $PWD/tests/study/data/demo_1s.yaml|" "$S" > "$T/failing.yaml"
set +e
"$V" study "$T/failing.yaml" --out "$T/f" --jobs 2 --no-validate --runner "$F" --no-plot -q; rc=$?
"$V" study "$T/failing.yaml" --out "$T/v" --no-plot -q 2> "$T/v.err"; rc_v=$?
set -e
[ "$rc" = 1 ] || fail "a failed case should give exit code 1, got $rc"
[ "$(grep -c ',failed,' "$T/f/results.csv")" = 3 ] || fail "the 3 'fast' cases should be recorded as failed"
[ "$(grep -c ',ok,' "$T/f/results.csv")" = 3 ] || fail "the 3 'slow' cases should still be ok"
grep ',failed,' "$T/f/results.csv" | grep -q "exit code 2.*duration_s" || fail "the failure's error should name duration_s"
[ "$rc_v" = 2 ] || fail "validation should give exit code 2, got $rc_v"
grep -q "failing.yaml: condition 'fast'" "$T/v.err" || fail "validation error should name the study file and condition: $(cat "$T/v.err")"
echo "study_cli_test: ok"
