# Tuning over the teleop chain: the expert's press depth (how far the haptic fixture lets the
# commanded probe go below the surface, the force the operator asks for) against the link delay
# each way, 2 seeds per point, on a shortened teleop_demo (5 s of teleoperation, coarse sweep
# volume, no images) with the operator reaching the surface after 1.5 s. Trade-off: follower tracking of the commanded pose vs peak contact force.
# Run: vhmmt tune scenarios/tuning/teleop_delay_press.yaml --out out/tune_teleop --jobs 2
name: teleop_delay_press
base: ../teleop_demo.yaml
set:
  output: {frames: false, video: false, lcm_log: false}
  teleop.duration_s: 6.0
  teleop.calibration_views: 8
  teleop.cloud_frames: 4
  teleop.console_png_every: 0
  teleop.sweep: {pass_duration_s: 3.0, frame_hz: 15, volume_spacing_m: 0.001}
  teleop.operator_waypoints:     # down onto the large vessel within 1.5 s, then along it
    - {t: 0.0, xyz: [-0.045, 0.010, 0.020], rpy: [0, 0, 1.5708]}
    - {t: 1.5, xyz: [-0.045, 0.010, 0.000], rpy: [0, 0, 1.5708]}
    - {t: 5.5, xyz: [0.000, 0.010, 0.000], rpy: [0, 0, 1.5708]}
grid:
  - key: teleop.press_depth_m
    values: [0.002, 0.005, 0.010]
  - key: teleop.delay_s
    values: [0.1, 0.5]
seeds: [1, 2]
metrics:
  - {name: command_tracking_rms_m, label: "follower tracking of the commanded pose, RMS (m)"}
  - {name: max_contact_force_n, label: "peak contact force (N)"}
  - {name: max_indentation_m, label: "peak indentation (m)"}
  - {name: haptic_force_max_n, label: "peak haptic force at the expert (N)"}
  - {name: measured_delay_e2f_s, label: "measured expert-to-follower delay (s)"}
pareto: {x: command_tracking_rms_m, y: max_contact_force_n}
