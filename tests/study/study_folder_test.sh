#!/usr/bin/env bash
# The output folder of `vhmmt study`, `vhmmt tune`, `study merge` and `vhmmt report`, with the
# stand-in runner tests/study/data/fake_run.sh: an unreadable results/ID.json is moved aside and
# its case runs again (study and tune); a second scheduler of overlapping cases is refused while
# non-overlapping shards share the folder; a case whose run folder vanishes fails alone; a folder
# of another study or sweep is refused before anything is written (adding subjects resumes);
# --shard is strict and --list follows it; a failed merge writes nothing and conflicting shard
# results are refused in any argument order; report exit codes; --out naming a file; the
# report's plotting child dies with it.
set -euo pipefail
BIN=${1:-build/bin}
V="$BIN/vhmmt"
T=$(mktemp -d /tmp/vhmmt_study_folder.XXXXXX)
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done; rm -rf "$T"; }
trap cleanup EXIT
F="$PWD/tests/study/data/fake_run.sh"
fail() { echo "FAIL: $*" >&2; exit 1; }
# rc_of CMD...: its exit code, stderr in $T/err
rc_of() { set +e; "$@" 2> "$T/err" > "$T/out.txt"; local rc=$?; set -e; echo "$rc"; }
expect() {  # expect RC TEXT CMD...: exit code RC and TEXT in stderr
  local want=$1 text=$2; shift 2
  local rc; rc=$(rc_of "$@")
  [ "$rc" = "$want" ] || fail "$* -> rc $rc (want $want): $(cat "$T/err")"
  grep -qF -- "$text" "$T/err" || fail "$* -> stderr lacks '$text': $(cat "$T/err")"
}
mk() { sed -e "s|base: demo_1s.yaml|base: $PWD/tests/study/data/demo_1s.yaml|" "${@:2}" tests/study/data/mini.yaml > "$T/$1"; }
mk s.yaml
mk other.yaml -e 's/^name: mini/name: other/'
mk fewer.yaml -e 's/count: 3/count: 2/'
mk more.yaml -e 's/count: 3/count: 4/'
S="$T/s.yaml"
A=(--runner "$F" --no-plot -q)

# #1 an unreadable result is not done: moved aside (nothing lost), the case runs again
"$V" study "$S" --out "$T/r" "${A[@]}"
id=$(ls "$T/r/results" | head -1); id=${id%.json}
head -c 20 "$T/r/results/$id.json" > "$T/x" && mv "$T/x" "$T/r/results/$id.json"
: > "$T/empty.json"
FAKE_RUN_LOG="$T/log1" "$V" study "$S" --out "$T/r" "${A[@]}" 2> "$T/err"
[ "$(cat "$T/log1")" = "start $id" ] || fail "only $id should run again: $(cat "$T/log1" 2>/dev/null)"
grep -qF "$T/r/results/$id.json" "$T/err" && grep -q "unreadable" "$T/err" || fail "no warning naming the file: $(cat "$T/err")"
[ "$(head -c 20 "$T/r/results/$id.json.corrupt")" = "$(head -c 20 "$T/r/results/$id.json")" ] || fail "the bad file was not kept"
[ "$(grep -c ',ok,' "$T/r/results.csv")" = 6 ] || fail "6 ok cases expected after the rerun"
cat > "$T/sweep.yaml" <<EOT
base: $PWD/tests/study/data/demo_1s.yaml
grid:
  - {key: controller.otg_limit_scale, values: [0.5, 1.0]}
metrics:
  - {name: rms, path: tracking_rms_m}
EOT
"$V" tune "$T/sweep.yaml" --out "$T/tu" "${A[@]}"
tid=$(ls "$T/tu/results" | head -1); tid=${tid%.json}
: > "$T/tu/results/$tid.json"
FAKE_RUN_LOG="$T/log2" "$V" tune "$T/sweep.yaml" --out "$T/tu" "${A[@]}" 2> "$T/err"
[ "$(cat "$T/log2")" = "start $tid" ] || fail "tune: only $tid should run again"
[ -e "$T/tu/results/$tid.json.corrupt" ] && grep -q "$tid.json" "$T/err" || fail "tune: bad result not moved aside"

# #2 overlapping schedulers in one folder: refused (exit 2, folder and PID); other shards run
# 2 s per case: the checks below must run while shard 1/2 still holds its lock, also on a loaded machine
FAKE_RUN_SLEEP=2 "$V" study "$S" --out "$T/c" --shard 1/2 --jobs 1 "${A[@]}" & PIDS+=($!)
for _ in $(seq 1 100); do [ -s "$T/c/.lock-shard-1-of-2" ] && break; sleep 0.05; done
expect 2 "$T/c: process ${PIDS[0]} is running shard 1/2 in this folder, whose cases overlap shard 1/1" \
  "$V" study "$S" --out "$T/c" "${A[@]}"
expect 2 "process ${PIDS[0]} is running shard 1/2" "$V" study "$S" --out "$T/c" --shard 1/2 "${A[@]}"
"$V" study "$S" --out "$T/c" --shard 2/2 "${A[@]}" || fail "shard 2/2 beside shard 1/2 should run"
wait "${PIDS[0]}" || fail "shard 1/2 failed"
[ "$(ls "$T/c/results" | wc -l)" = 6 ] || fail "both shards should have recorded their cases"
# a case whose run folder disappears (another process deleted it) fails alone
victim=$("$V" study "$S" --list | awk '$1 == 2 { print $2 }')
printf '#!/usr/bin/env bash\n"%s" "$@"; rc=$?\n[ "$(basename "$2" .yaml)" = %s ] && rm -rf "$4"\nexit $rc\n' "$F" "$victim" > "$T/vanish.sh"
chmod +x "$T/vanish.sh"
rc=$(rc_of "$V" study "$S" --out "$T/v" --runner "$T/vanish.sh" --no-plot -q)
[ "$rc" = 1 ] || fail "a vanished run folder should fail its case (exit 1), got $rc: $(cat "$T/err")"
[ "$(grep -c ',ok,' "$T/v/results.csv")" = 5 ] && grep ',failed,' "$T/v/results.csv" | grep -q "$victim" \
  || fail "5 cases ok and $victim failed expected"

# #3 another study's or sweep's folder: refused before anything is written
cp "$T/r/study.json" "$T/before.json"
expect 2 "$T/r: belongs to study 'mini'" "$V" study "$T/other.yaml" --out "$T/r" "${A[@]}"
expect 2 "$T/r: belongs to study 'mini'" "$V" tune "$T/sweep.yaml" --out "$T/r" "${A[@]}"
cmp "$T/r/study.json" "$T/before.json" || fail "the refused run changed study.json"
[ ! -e "$T/r/table.csv" ] || fail "the refused tune wrote into the study folder"
expect 2 "$T/tu: belongs to tune 'sweep'" "$V" study "$S" --out "$T/tu" "${A[@]}"
expect 2 "is the output folder of tune 'sweep'" "$V" report "$T/tu" --no-plot -q
expect 2 "is the output folder of tune 'sweep'" "$V" study merge --out "$T/mt" "$T/tu" --no-plot -q
[ ! -e "$T/mt" ] || fail "the refused merge created its --out"
FAKE_RUN_LOG="$T/log3" "$V" study "$T/more.yaml" --out "$T/r" "${A[@]}"  # a subject added: resume
[ "$(wc -l < "$T/log3")" = 2 ] || fail "adding a subject should run its 2 cases only"

# #11 --shard: exactly i/N; --list lists the shard's cases
for bad in 1/2/3 2/2x ' 1/2' +1/2 1/ /2 0/2; do
  expect 2 "--shard: '$bad'" "$V" study "$S" --out "$T/sh" --shard "$bad" "${A[@]}"
  expect 2 "--shard: '$bad'" "$V" study "$S" --list --shard "$bad"
done
[ ! -e "$T/sh" ] || fail "a bad --shard created the folder"
[ "$("$V" study "$S" --list --shard 2/2 | awk '{ print $1 }' | tr '\n' ' ')" = "1 3 5 " ] || fail "--list --shard 2/2"

# #12, #13 merge: every shard checked first; conflicting results refused in any order
"$V" study "$S" --out "$T/sA" --shard 1/2 "${A[@]}"
"$V" study "$S" --out "$T/sB" --shard 2/2 "${A[@]}"
"$V" study "$T/fewer.yaml" --out "$T/o" --shard 1/2 "${A[@]}"
expect 2 "$T/o: key 'digest'" "$V" study merge --out "$T/m1" "$T/sA" "$T/o" --no-plot -q
[ ! -e "$T/m1" ] || fail "a failed merge left $T/m1"
cp -r "$T/sA" "$T/sAf"
f=$(ls "$T/sAf/results" | head -1); lbl=$(grep -o '"label": "[^"]*"' "$T/sAf/results/$f" | cut -d'"' -f4)
sed -i 's/"status": "ok"/"status": "failed"/' "$T/sAf/results/$f"
expect 2 "case $lbl (${f%.json}) has different results in $T/sA (ok) and $T/sAf (failed)" \
  "$V" study merge --out "$T/m2" "$T/sA" "$T/sAf" "$T/sB" --no-plot -q
expect 2 "case $lbl (${f%.json}) has different results in $T/sAf (failed) and $T/sA (ok)" \
  "$V" study merge --out "$T/m2" "$T/sAf" "$T/sA" "$T/sB" --no-plot -q
[ ! -e "$T/m2" ] || fail "a refused merge left $T/m2"
cp -r "$T/sA" "$T/sA2"  # overlapping shards with equal results merge
"$V" study merge --out "$T/m3" "$T/sA" "$T/sA2" "$T/sB" --no-plot -q || fail "overlapping equal shards"
"$V" study "$S" --out "$T/r0" "${A[@]}"
cmp "$T/m3/results.csv" "$T/r0/results.csv" || fail "merged results differ from a single run"

# #18 report: 0 ok, 1 failed or missing cases, 2 bad input; a truncated study.json is unreadable
"$V" report "$T/r0" --no-plot -q || fail "report of a complete study should exit 0"
"$V" report --help | grep -q "Exit codes" || fail "report --help lists no exit codes"
sed -e 's/controller.otg_limit_scale: 0.8}/controller.otg_limit_scale: 0.8, duration_s: -1}/' "$S" > "$T/failing.yaml"
set +e; "$V" study "$T/failing.yaml" --out "$T/f" --no-validate "${A[@]}"; set -e
expect 1 "3 failed, 0 missing" "$V" report "$T/f" --no-plot
rm "$T/r0/results/$id.json"
expect 1 "0 failed, 1 missing" "$V" report "$T/r0" --no-plot
mkdir "$T/e"
expect 2 "$T/e: no study.json" "$V" report "$T/e" --no-plot -q
head -c 100 "$T/r0/study.json" > "$T/x" && mv "$T/x" "$T/r0/study.json"
expect 2 "$T/r0/study.json: unreadable" "$V" report "$T/r0" --no-plot -q

# #19 a validation error names the study file, the condition and a case file that exists
expect 2 "failing.yaml: condition 'fast'" "$V" study "$T/failing.yaml" --out "$T/val" --no-plot -q
named=$(grep -o "$T/val/[^:]*\.yaml" "$T/err" | head -1)
[ -n "$named" ] && [ -e "$named" ] || fail "the validation error names no existing file: $(cat "$T/err")"

# #24 --out naming a file
touch "$T/afile"
expect 2 "$T/afile: --out names a file" "$V" study "$S" --out "$T/afile" "${A[@]}"
expect 2 "$T/afile: --out names a file" "$V" tune "$T/sweep.yaml" --out "$T/afile" "${A[@]}"
expect 2 "$T/afile: --out names a file" "$V" study merge --out "$T/afile" "$T/sA" --no-plot -q

# #25 the report's plotting child dies with the report (SIGKILL)
if /usr/bin/python3 -c 'import matplotlib' 2> /dev/null; then
  "$V" report "$T/m3" -q & rp=$!; PIDS+=($rp)
  child=""
  for _ in $(seq 1 200); do child=$(pgrep -P "$rp" || true); [ -n "$child" ] && break; sleep 0.02; done
  [ -n "$child" ] || fail "no plotting child seen"
  kill -9 "$rp"; wait "$rp" 2>/dev/null || true
  for _ in $(seq 1 50); do kill -0 "$child" 2>/dev/null || break; sleep 0.05; done
  ! kill -0 "$child" 2>/dev/null || fail "the plotting child $child outlived the killed report"
fi
echo "study_folder_test: ok"
