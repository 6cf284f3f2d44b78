# The paper's five conditions with today's scripted operator (scenarios/teleop_demo.yaml: fixed
# probe waypoints, no simulated sonographer), 3 "subjects" that differ only in their scenario
# seed (sensor noise). It exercises the whole study pipeline on real teleoperation runs before
# the sonographer lands; its measures are the chain's own (tracking, force, preview quality), not
# the paper's. Run: vhmmt study scenarios/studies/paper_scripted.yaml --out out/paper_scripted
name: paper_scripted
base: ../teleop_demo.yaml
seed: 2026
order: latin_square
set:
  setup_seed: 2026  # one calibrated system and sweep for every subject (scenarios/README.md)
  output.frames: false
  output.video: false
  output.lcm_log: false
  teleop.console_png_every: 0
subjects:
  count: 3
  seed_key: ""
conditions:
  - {name: mmt_0, set: {teleop.mode: mmt, teleop.delay_s: 0.0}}
  - {name: mmt_500, set: {teleop.mode: mmt, teleop.delay_s: 0.5}}
  - {name: vhmmt_500, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5}}
  - {name: mmt_1000, set: {teleop.mode: mmt, teleop.delay_s: 1.0}}
  - {name: vhmmt_1000, set: {teleop.mode: vhmmt, teleop.delay_s: 1.0}}
measures:
  - {name: command_tracking_rms_m, path: command_tracking_rms_m, label: "Probe vs command RMS (m)"}
  - {name: max_contact_force_n, path: max_contact_force_n, label: "Max contact force (N)"}
  - {name: haptic_force_max_n, path: haptic_force_max_n, label: "Max haptic force (N)"}
  - {name: preview_ncc_mean, path: preview_ncc_mean, label: "Preview NCC"}
  - {name: measured_delay_e2f_s, path: measured_delay_e2f_s, label: "Measured delay expert->follower (s)"}
comparisons:
  - {name: "500 ms", a: mmt_500, b: vhmmt_500}
  - {name: "1000 ms", a: mmt_1000, b: vhmmt_1000}
  - {name: "VH-MMT 500 ms vs MMT 0 ms", a: mmt_0, b: vhmmt_500}
tables:
  - {name: by_condition, title: "Chain measures by condition (scripted operator)", layout: conditions,
     measures: [command_tracking_rms_m, max_contact_force_n, haptic_force_max_n]}
  - {name: comparisons, title: "Paired comparisons (scripted operator)", layout: comparisons,
     measures: [command_tracking_rms_m, max_contact_force_n]}
plot: {x: teleop.delay_s, series: teleop.mode}
