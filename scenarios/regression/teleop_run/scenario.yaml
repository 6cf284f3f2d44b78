# A short VH-MMT teleoperation at 500 ms each way: calibration (8 views), a 2-pass sweep, 6 s of
# teleoperation down onto the large vessel and along it. Follower tracking of the commanded
# pose, forces, goals and the link delay the run measured.
name: teleop_run
seed: 1
output: {frames: false, video: false, lcm_log: false}
teleop:
  mode: vhmmt
  delay_s: 0.5
  duration_s: 6.0
  sweep: {lines_y_m: [-0.012, 0.012], x_range_m: [-0.065, 0.065], pass_duration_s: 3.0, force_n: 6.0, frame_hz: 30}
  rates: {goal_hz: 200, state_hz: 100, live_us_hz: 10, rgb_hz: 2, console_hz: 10}
  cloud_frames: 4
  calibration_views: 8
  console_png_every: 0
  operator_waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 1.5, xyz: [-0.045, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 4.5, xyz: [0.000, 0.010, 0.000], rpy: [0, 0, 1.5708]}
