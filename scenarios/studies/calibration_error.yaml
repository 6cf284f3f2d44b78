# Beyond the paper: how much hand-eye calibration error VH-MMT tolerates. The error is injected
# on purpose on top of the ArUco calibration (teleop.calibration_error.sTr_mm, 0 to 5 mm) with
# 500 ms delay; conventional MMT at the same delay is the reference (its console shows no preview,
# so the registration matters less). 8 subjects x 7 conditions.
# Run: vhmmt study scenarios/studies/calibration_error.yaml --out out/calibration_error
name: calibration_error
base: ../task_paper.yaml
seed: 2028
order: latin_square
set:
  operator.type: sonographer
  setup_seed: 2026  # one calibrated system and sweep for every subject (scenarios/README.md)
subjects:
  count: 8
  seed_key: operator.subject_seed
conditions:
  - {name: mmt_500, set: {teleop.mode: mmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 0.0}}
  - {name: vhmmt_err0mm, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 0.0}}
  - {name: vhmmt_err1mm, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 1.0}}
  - {name: vhmmt_err2mm, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 2.0}}
  - {name: vhmmt_err3mm, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 3.0}}
  - {name: vhmmt_err4mm, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 4.0}}
  - {name: vhmmt_err5mm, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, teleop.calibration_error.sTr_mm: 5.0}}
measures:
  - {name: time_finding_s, path: task.time_finding_s, label: "Vessel finding (s)"}
  - {name: time_total_s, path: task.time_total_s, label: "Total (s)"}
  - {name: lateral_rmse_px, path: task.lateral_rmse_px, label: "Lateral RMSE (px)"}
  - {name: ecc_large_sd, path: task.ecc_large_sd, label: "Eccentricity SD in sweep, large vessel"}
  - {name: waiting_time_s, path: task.proxies.waiting_time_s, label: "Waiting time (s)"}
  - {name: completed, path: task.completed, label: "Task completed (1/0)"}
comparisons:
  - {name: "1 mm vs 0 mm", a: vhmmt_err0mm, b: vhmmt_err1mm}
  - {name: "2 mm vs 0 mm", a: vhmmt_err0mm, b: vhmmt_err2mm}
  - {name: "3 mm vs 0 mm", a: vhmmt_err0mm, b: vhmmt_err3mm}
  - {name: "4 mm vs 0 mm", a: vhmmt_err0mm, b: vhmmt_err4mm}
  - {name: "5 mm vs 0 mm", a: vhmmt_err0mm, b: vhmmt_err5mm}
  - {name: "5 mm vs MMT", a: mmt_500, b: vhmmt_err5mm}
tables:
  - {name: by_error, title: "Measures by calibration error (VH-MMT, 500 ms)", layout: conditions, measures: [time_finding_s, time_total_s, lateral_rmse_px]}
  - {name: error_vs_none, title: "Calibration error against none", layout: comparisons, measures: [time_total_s, lateral_rmse_px]}
plot: {x: teleop.calibration_error.sTr_mm, series: teleop.mode}
