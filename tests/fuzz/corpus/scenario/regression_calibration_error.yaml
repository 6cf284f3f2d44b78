# Hand-eye calibration from 16 rendered ArUco views, plus 2 mm / 1 deg of sTr error injected on
# purpose: the estimate's own error and the error of the calibration in use. 1 s of teleop.
name: calibration_error
seed: 4
output: {frames: false, video: false, lcm_log: false}
teleop:
  mode: vhmmt
  delay_s: 0.5
  duration_s: 1.0
  sweep: {lines_y_m: [0.0], x_range_m: [-0.03, 0.03], pass_duration_s: 1.0, force_n: 6.0, frame_hz: 30}
  cloud_frames: 2
  calibration_views: 16
  calibration_error: {sTr_mm: 2.0, sTr_deg: 1.0}
  console_png_every: 0
  operator_waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 1.0, xyz: [-0.045, 0.010, 0.010], rpy: [0, 0, 1.5708]}
