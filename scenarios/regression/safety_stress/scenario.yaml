# Safety stress: the script asks for 40 N (above the 20 N force limit) and lets the force loop
# push up to 5 cm below the path; the motion guard's depth (2 cm for Algorithm 1, docs/safety.md)
# stops it first, so no goal is rejected; the torque-level cap holds the force near 0.8 x the
# limit, the peak stays within it, and the robot must not stop.
name: safety_stress
duration_s: 6.0
seed: 1
rates: {ultrasound_hz: 0, rgbd_hz: 0, video_hz: 0}
safety: {force_limit_n: 20}
goal:
  force_gain_m_per_ns: 0.004
  max_press_depth_m: 0.05
  waypoints:
    - {t: 0.0, xyz: [0.0, 0.010, 0.030], rpy: [0, 0, 1.5708]}
    - {t: 1.0, xyz: [0.0, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 40}
    - {t: 5.0, xyz: [0.0, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 40}
output: {frames: false, video: false, lcm_log: false}
