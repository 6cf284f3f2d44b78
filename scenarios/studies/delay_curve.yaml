# Beyond the paper: completion time and accuracy against one-way delay, 0 to 3 s, for
# conventional MMT and VH-MMT (the paper measured 0, 0.5 and 1 s). 8 subjects x 14 conditions.
# Run: vhmmt study scenarios/studies/delay_curve.yaml --out out/delay_curve
name: delay_curve
base: ../task_paper.yaml
seed: 2027
order: latin_square
set:
  operator.type: sonographer
  setup_seed: 2026  # one calibrated system and sweep for every subject (scenarios/README.md)
subjects:
  count: 8
  seed_key: operator.subject_seed
conditions:
  - {name: mmt_0, set: {teleop.mode: mmt, teleop.delay_s: 0.0}}
  - {name: vhmmt_0, set: {teleop.mode: vhmmt, teleop.delay_s: 0.0}}
  - {name: mmt_250, set: {teleop.mode: mmt, teleop.delay_s: 0.25}}
  - {name: vhmmt_250, set: {teleop.mode: vhmmt, teleop.delay_s: 0.25}}
  - {name: mmt_500, set: {teleop.mode: mmt, teleop.delay_s: 0.5}}
  - {name: vhmmt_500, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5}}
  - {name: mmt_1000, set: {teleop.mode: mmt, teleop.delay_s: 1.0}}
  - {name: vhmmt_1000, set: {teleop.mode: vhmmt, teleop.delay_s: 1.0}}
  - {name: mmt_1500, set: {teleop.mode: mmt, teleop.delay_s: 1.5}}
  - {name: vhmmt_1500, set: {teleop.mode: vhmmt, teleop.delay_s: 1.5}}
  - {name: mmt_2000, set: {teleop.mode: mmt, teleop.delay_s: 2.0}}
  - {name: vhmmt_2000, set: {teleop.mode: vhmmt, teleop.delay_s: 2.0}}
  - {name: mmt_3000, set: {teleop.mode: mmt, teleop.delay_s: 3.0}}
  - {name: vhmmt_3000, set: {teleop.mode: vhmmt, teleop.delay_s: 3.0}}
measures:
  - {name: time_finding_s, path: task.time_finding_s, label: "Vessel finding (s)"}
  - {name: time_total_s, path: task.time_total_s, label: "Total (s)"}
  - {name: lateral_rmse_px, path: task.lateral_rmse_px, label: "Lateral RMSE (px)"}
  - {name: ecc_large_sd, path: task.ecc_large_sd, label: "Eccentricity SD in sweep, large vessel"}
  - {name: waiting_time_s, path: task.proxies.waiting_time_s, label: "Waiting time (s)"}
  - {name: completed, path: task.completed, label: "Task completed (1/0)"}
comparisons:
  - {name: "0 ms", a: mmt_0, b: vhmmt_0}
  - {name: "250 ms", a: mmt_250, b: vhmmt_250}
  - {name: "500 ms", a: mmt_500, b: vhmmt_500}
  - {name: "1000 ms", a: mmt_1000, b: vhmmt_1000}
  - {name: "1500 ms", a: mmt_1500, b: vhmmt_1500}
  - {name: "2000 ms", a: mmt_2000, b: vhmmt_2000}
  - {name: "3000 ms", a: mmt_3000, b: vhmmt_3000}
tables:
  - {name: by_delay, title: "Measures by mode and delay", layout: conditions, measures: [time_finding_s, time_total_s, lateral_rmse_px]}
  - {name: mmt_vs_vhmmt, title: "MMT vs VH-MMT at each delay", layout: comparisons, measures: [time_total_s, lateral_rmse_px]}
plot: {x: teleop.delay_s, series: teleop.mode}
