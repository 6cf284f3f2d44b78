# Gravity hold: one goal held in free space for 3 s (Algorithm 1 compensates gravity; the
# arm must stay put). Tracking error and the final probe-goal distance.
name: gravity_hold
duration_s: 3.0
seed: 1
rates: {ultrasound_hz: 0, rgbd_hz: 0, video_hz: 0}
goal:
  waypoints:
    - {t: 0.0, xyz: [0.0, 0.0, 0.08], rpy: [0, 0, 1.5708]}
output: {frames: false, video: false, lcm_log: false}
