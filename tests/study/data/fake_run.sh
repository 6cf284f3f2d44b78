#!/usr/bin/env bash
# Stand-in for `vhmmt run CASE.yaml --out DIR --quiet` in the study scheduler tests: writes a
# summary.json whose numbers are a checksum of the case file (deterministic, distinct per case)
# after FAKE_RUN_SLEEP seconds; a case whose scenario has `duration_s: -1` fails like vhmmt run.
# Appends "start CASE" to $FAKE_RUN_LOG when set. Replaces itself by nothing: no child processes.
set -eu
[ "$1" = run ] && [ "$3" = --out ] || { echo "usage: fake_run.sh run CASE --out DIR" >&2; exit 2; }
case_file=$2; out=$4
[ -n "${FAKE_RUN_LOG:-}" ] && echo "start $(basename "$case_file" .yaml)" >> "$FAKE_RUN_LOG"
if grep -q 'duration_s: -1' "$case_file"; then
  echo "vhmmt: configuration error: $case_file: key 'duration_s': -1 is outside [0.001, 36000]" >&2
  exit 2
fi
sleep "${FAKE_RUN_SLEEP:-0}"
sum=$(cksum < "$case_file" | cut -d' ' -f1)
mkdir -p "$out"
printf '{"tracking_rms_m": %s.%06d, "final_error_m": %s, "ik_failures": 0, "task": {"time_total_s": %s}}\n' \
  $((sum % 7)) $((sum % 1000003)) $((sum % 101)) $((sum % 997)) > "$out/summary.json"
