# teleop_demo.yaml in conventional MMT (the preview covered, the rest identical): the whole chain in lockstep with 500 ms delay each way (the paper's short delay):
# autonomous sweep -> sweep volume and point-cloud fixture at the expert -> alignment -> the
# operator finds the large vessel, sweeps along it to the bifurcation and follows the branch.
# Writes console/ (PNG frames and console.mp4), summary.json (preview_ncc_mean,
# calibration_error_mm/deg, haptic_force_max_n, ...), sweep.nrrd and cloud.ply.
name: teleop_demo_mmt
seed: 1
controller:
  type: algorithm1
output: {frames: true, video: true, camera_width: 320, camera_height: 240}
teleop:
  mode: mmt
  delay_s: 0.5
  duration_s: 16.0
  sweep:
    lines_y_m: [-0.012, 0.012]
    x_range_m: [-0.065, 0.065]
    pass_duration_s: 5.0
    force_n: 6.0
    frame_hz: 30
  rates: {goal_hz: 200, state_hz: 100, live_us_hz: 10, rgb_hz: 2, console_hz: 10}
  cloud_frames: 8
  calibration_error: {sTr_mm: 0.0, sTr_deg: 0.0}
  press_depth_m: 0.004
  operator_waypoints:            # probe targets in the phantom frame, seconds after alignment
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 2.0, xyz: [-0.045, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 7.0, xyz: [0.000, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 12.0, xyz: [0.040, -0.009, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 14.0, xyz: [0.040, -0.009, 0.020], rpy: [0, 0, 1.5708]}
