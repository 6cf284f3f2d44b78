name: task_paper
seed: 1
controller:
  type: algorithm1
output: {frames: true, video: true, camera_width: 320, camera_height: 240}
operator:
  type: sonographer
  subject_seed: 7
teleop:
  mode: vhmmt
  delay_s: 0.5
  duration_s: 600.0
  sweep:
    lines_y_m: [-0.012, 0.012]
    x_range_m: [-0.065, 0.065]
    pass_duration_s: 5.0
    force_n: 6.0
    frame_hz: 30
  rates: {goal_hz: 200, state_hz: 100, live_us_hz: 15, rgb_hz: 2, console_hz: 15}
  cloud_frames: 8
  calibration_error: {sTr_mm: 0.0, sTr_deg: 0.0}
