#!/usr/bin/env bash
# vhmmt video on the command line: a scenario is run and rendered; its log replayed side by side
# (the same run twice) at 640x360 with a moving camera; ffprobe checks codec, size and frame
# count; bad options exit 2 naming the option. The time window: --to past the log's end clamps,
# bad times are refused, PNGs carry the drawn frame's time; scenario files of one name run into
# their own folders; a scenario without a log is refused before it runs.
set -euo pipefail
BIN=${1:-build/bin}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cat > "$T/s.yaml" <<'YAML'
name: clip
duration_s: 1.0
rates: {ultrasound_hz: 10, rgbd_hz: 0, video_hz: 0}
goal:
  waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.060], rpy: [0, 0, 1.5708]}
    - {t: 1.0, xyz: [-0.020, 0.010, 0.030], rpy: [0, 0, 1.5708]}
output: {frames: false, video: false, lcm_log: true}
YAML
"$BIN/vhmmt" video "$T/s.yaml" --out "$T/a.mp4" --size 320x240 --fps 10 -q
probe() { ffprobe -v error -select_streams v:0 -count_frames -show_entries stream=codec_name,width,height,nb_read_frames -of csv=p=0 "$1"; }
[ "$(probe "$T/a.mp4")" = "h264,320,240,11" ]
python3 -c "import json,sys; j=json.load(open(sys.argv[1])); assert j['frames'] == 11 and j['render_ms_per_frame'] > 0, j" "$T/a.mp4.json"

LOG="$T/run_s/run.lcm"
"$BIN/vhmmt" video --from-log "$LOG" --from-log "$LOG" --layout side-by-side --panel both --size 640x360 --fps 5 \
  --camera-path "0:overview,1:probe" --label A --label B --png-at 0.6 --out "$T/b.mp4" -q
[ "$(probe "$T/b.mp4")" = "h264,640,360,6" ]
[ -f "$T/b_frame_0.600.png" ]

rc=0; "$BIN/vhmmt" video --from-log "$LOG" --size 4000x3000 --out "$T/c.mp4" -q 2> "$T/e1" || rc=$?
[ "$rc" = 2 ] && grep -q "option --size" "$T/e1"
rc=0; "$BIN/vhmmt" video --from-log "$LOG" --camera-path "0:overview,x" --out "$T/c.mp4" -q 2> "$T/e2" || rc=$?
[ "$rc" = 2 ] && grep -q "option --camera-path" "$T/e2"
rc=0; "$BIN/vhmmt" video --from-log "$LOG" --layout side-by-side --out "$T/c.mp4" -q 2> "$T/e3" || rc=$?
[ "$rc" = 2 ] && grep -q "needs 2 runs" "$T/e3"
[ ! -e "$T/c.mp4" ]

# D12: a --to past the log's end (1 s) ends the video there, with one note on stderr
"$BIN/vhmmt" video --from-log "$LOG" --to 100 --fps 5 --size 320x180 --out "$T/d.mp4" -q 2> "$T/e4"
[ "$(probe "$T/d.mp4")" = "h264,320,180,6" ]
dur=$(ffprobe -v error -show_entries format=duration -of csv=p=0 "$T/d.mp4")
python3 -c "import sys; d=float(sys.argv[1]); assert 1.0 <= d <= 1.5, d" "$dur"
[ "$(grep -c "past the end of the log" "$T/e4")" = 1 ]
# D13: negative, inverted and outside times are errors naming the option, before any output
for bad in "--to -1:option --to" "--from -1:option --from" "--from 0.8 --to 0.4:options --from/--to" \
           "--png-at -1:option --png-at" "--png-at 99:option --png-at: 99.000 s is outside the video"; do
  rc=0; "$BIN/vhmmt" video --from-log "$LOG" ${bad%%:*} --out "$T/f.mp4" -q 2> "$T/e5" || rc=$?
  [ "$rc" = 2 ] && grep -q -- "${bad#*:}" "$T/e5" || { echo "not refused: ${bad%%:*}"; cat "$T/e5"; exit 1; }
done
grep -q "(the log spans \[0\.[0-9]*, 1\.000\] s)" "$T/e5"  # the --png-at 99 message names the log's span
[ ! -e "$T/f.mp4" ]
# a PNG is the frame nearest its time, named by the frame's time (0.5 s at 5 fps: 0.6 s)
"$BIN/vhmmt" video --from-log "$LOG" --png-at 0.5 --fps 5 --size 320x180 --out "$T/g.mp4" -q
[ -f "$T/g_frame_0.600.png" ] && [ ! -e "$T/g_frame_0.500.png" ]

# D14: two scenario files of one name (different folders) run into their own folders
mkdir -p "$T/A" "$T/B"
sed 's/^name: clip/name: first/' "$T/s.yaml" > "$T/A/x.yaml"
sed 's/^name: clip/name: first/; s/0.010, 0.030/0.000, 0.030/' "$T/s.yaml" > "$T/B/x.yaml"
"$BIN/vhmmt" video "$T/A/x.yaml" "$T/B/x.yaml" --layout side-by-side --panel scene --size 640x360 --fps 5 \
  --out "$T/sbs/h.mp4" -q
[ -f "$T/sbs/run_x/run.lcm" ] && [ -f "$T/sbs/run_x_2/run.lcm" ]
! cmp -s "$T/sbs/run_x/state.csv" "$T/sbs/run_x_2/state.csv"
python3 -c "import json,sys; l=json.load(open(sys.argv[1]))['labels']; assert l == ['first (run_x)', 'first (run_x_2)'], l" \
  "$T/sbs/h.mp4.json"

# D15: a scenario without an LCM log is refused before it runs
sed 's/lcm_log: true/lcm_log: false/' "$T/s.yaml" > "$T/nolog.yaml"
rc=0; "$BIN/vhmmt" video "$T/nolog.yaml" --out "$T/nl/i.mp4" -q 2> "$T/e6" || rc=$?
[ "$rc" = 2 ] && grep -q "key 'output.lcm_log' is false" "$T/e6"
[ ! -e "$T/nl/run_nolog" ]
echo "video_cli_test: ok"
