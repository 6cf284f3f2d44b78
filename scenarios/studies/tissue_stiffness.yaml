# Beyond the paper, from its future work ("what level of motion, deformation, or registration
# error can be handled"; "the US image depends also on the pressure applied"): tissue
# deformation. The gel's contact stiffness (phantom.contact_stiffness_n_per_m; the phantom file's
# value is 6000 N/m) is varied from soft to stiff, MMT and VH-MMT at 500 ms delay. The re-sliced
# sweep does not deform with the pressure, so a softer patient should cost VH-MMT more.
# 8 subjects x 8 conditions. Run: vhmmt study scenarios/studies/tissue_stiffness.yaml --out out/tissue
name: tissue_stiffness
base: ../task_paper.yaml
seed: 2029
order: latin_square
set:
  operator.type: sonographer
  setup_seed: 2026  # one calibrated system and sweep for every subject (scenarios/README.md)
subjects:
  count: 8
  seed_key: operator.subject_seed
conditions:
  - {name: mmt_k2000, set: {teleop.mode: mmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 2000}}
  - {name: vhmmt_k2000, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 2000}}
  - {name: mmt_k4000, set: {teleop.mode: mmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 4000}}
  - {name: vhmmt_k4000, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 4000}}
  - {name: mmt_k6000, set: {teleop.mode: mmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 6000}}
  - {name: vhmmt_k6000, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 6000}}
  - {name: mmt_k12000, set: {teleop.mode: mmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 12000}}
  - {name: vhmmt_k12000, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5, phantom.contact_stiffness_n_per_m: 12000}}
measures:
  - {name: time_finding_s, path: task.time_finding_s, label: "Vessel finding (s)"}
  - {name: time_total_s, path: task.time_total_s, label: "Total (s)"}
  - {name: lateral_rmse_px, path: task.lateral_rmse_px, label: "Lateral RMSE (px)"}
  - {name: ecc_large_sd, path: task.ecc_large_sd, label: "Eccentricity SD in sweep, large vessel"}
  - {name: waiting_time_s, path: task.proxies.waiting_time_s, label: "Waiting time (s)"}
  - {name: completed, path: task.completed, label: "Task completed (1/0)"}
  - {name: ecc_large_mean, path: task.ecc_large_mean, label: "Eccentricity, large vessel"}
comparisons:
  - {name: "2000 N/m", a: mmt_k2000, b: vhmmt_k2000}
  - {name: "4000 N/m", a: mmt_k4000, b: vhmmt_k4000}
  - {name: "6000 N/m", a: mmt_k6000, b: vhmmt_k6000}
  - {name: "12000 N/m", a: mmt_k12000, b: vhmmt_k12000}
tables:
  - {name: by_stiffness, title: "Measures by tissue stiffness and mode (500 ms)", layout: conditions, measures: [time_total_s, lateral_rmse_px, ecc_large_mean]}
  - {name: mmt_vs_vhmmt, title: "MMT vs VH-MMT at each stiffness", layout: comparisons, measures: [time_total_s, lateral_rmse_px, ecc_large_mean]}
plot: {x: phantom.contact_stiffness_n_per_m, series: teleop.mode}
