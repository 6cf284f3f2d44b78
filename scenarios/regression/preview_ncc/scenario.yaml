# The visual model: the re-sliced preview against the simulator's true image at the commanded
# pose (NCC blurred to anatomy scale, raw NCC, coverage), 1 s each way, 9 s of teleoperation
# along the large vessel to the bifurcation.
name: preview_ncc
seed: 2
# every console frame is evaluated against the true image (output.preview_eval_hz above the console rate)
output: {frames: false, video: false, lcm_log: false, preview_eval_hz: 1000}
teleop:
  mode: vhmmt
  delay_s: 1.0
  duration_s: 9.0
  sweep: {lines_y_m: [-0.012, 0.012], x_range_m: [-0.065, 0.065], pass_duration_s: 3.0, force_n: 6.0, frame_hz: 30}
  rates: {goal_hz: 200, state_hz: 100, live_us_hz: 10, rgb_hz: 2, console_hz: 10}
  cloud_frames: 4
  calibration_views: 8
  console_png_every: 0
  operator_waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 1.5, xyz: [-0.045, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 6.0, xyz: [0.010, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 7.5, xyz: [0.030, -0.005, 0.000], rpy: [0, 0, 1.5708]}
