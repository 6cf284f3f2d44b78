# scenarios/task_paper.yaml in one of the paper's conditions: conventional MMT (preview covered)
# at 1.0 s delay each way. Only teleop.mode and teleop.delay_s differ from task_paper.yaml;
# with task_paper_vhmmt_1000.yaml, the two halves of the README's side-by-side task video
# (same subject, seed and sweep).
# The paper's five-step scanning task (Sec. II-C) performed by one simulated sonographer under one
# condition: (1) longitudinal view of the large vessel left of the marker, (2) transverse sweep
# from the board line to the bifurcation, (3) centre the bifurcation, (4) transverse sweep along
# the branch to the board line, (5) longitudinal view of the branch. The operator sees only the
# console and feels only the device (operator/, docs/operator.md). Select the condition with
# teleop.mode (mmt | vhmmt) and teleop.delay_s (0, 0.5, 1.0 in the paper); the subject with
# operator.subject_seed. teleop.duration_s is the task timeout. Writes console/ (console.mp4) and
# summary.json with the "task" object (steps, times, lateral RMSE, eccentricity, proxies).
# The chain's ExpertStation calls the Operator built by op::makeOperator(operator:).
name: task_paper
seed: 1
controller:
  type: algorithm1
output: {frames: true, video: true, camera_width: 320, camera_height: 240}
operator:
  type: sonographer
  subject_seed: 7
  # subject: {fitts_a_s: 0.2, sweep_speed_mps: 0.0015}   # optional explicit parameters
  # task: {step_timeout_s: 240}
teleop:
  mode: mmt
  delay_s: 1.0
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
