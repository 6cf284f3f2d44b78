# Preview fidelity on a fixed path: a scripted (blind) operator moves the commanded probe along
# the large vessel in a transverse plane, turns it 20 deg and follows the branch, turns it
# longitudinal and slides back, with VH-MMT at 1.0 s each way. The path does not depend on the
# images, so runs that differ only in the expert's visual model (teleop.sweep.*: voxel size,
# slice, compression model) are compared on identical poses: summary.json preview_ncc_* and
# preview_eval.csv (one row per evaluation, with the plane's angle to the sweep frames).
# Run: vhmmt run scenarios/preview_fidelity.yaml --out out/preview_fidelity (~20 s)
name: preview_fidelity
seed: 1
controller:
  type: algorithm1
output: {frames: false, video: false, lcm_log: false, camera_width: 320, camera_height: 240, preview_eval_hz: 5}
teleop:
  mode: vhmmt
  delay_s: 1.0
  duration_s: 44.0
  sweep:
    lines_y_m: [-0.012, 0.012]
    x_range_m: [-0.065, 0.065]
    pass_duration_s: 5.0
    force_n: 6.0
    frame_hz: 30
  rates: {goal_hz: 200, state_hz: 100, live_us_hz: 15, rgb_hz: 0, console_hz: 15}
  cloud_frames: 8
  press_depth_m: 0.002
  operator_waypoints:            # probe targets in the phantom frame, seconds after alignment
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 2.0, xyz: [-0.045, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 10.0, xyz: [0.000, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 14.0, xyz: [0.000, 0.010, 0.000], rpy: [0, 0, 1.2217]}
    - {t: 22.0, xyz: [0.030, 0.000, 0.000], rpy: [0, 0, 1.2217]}
    - {t: 26.0, xyz: [0.030, 0.000, 0.000], rpy: [0, 0, 0.0]}
    - {t: 34.0, xyz: [-0.030, 0.010, 0.000], rpy: [0, 0, 0.0]}
    - {t: 36.0, xyz: [-0.030, 0.010, 0.020], rpy: [0, 0, 0.0]}
