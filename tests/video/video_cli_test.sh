#!/usr/bin/env bash
# vhmmt video on the command line: a scenario is run and rendered; its log replayed side by side
# (the same run twice) at 640x360 with a moving camera; ffprobe checks codec, size and frame
# count; bad options exit 2 naming the option.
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
echo "video_cli_test: ok"
