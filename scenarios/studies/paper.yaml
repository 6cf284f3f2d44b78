# The paper's user study (Section "Experiments"): 15 subjects x 5 conditions (conventional MMT
# without delay as the control, MMT and VH-MMT at 500 ms and 1000 ms one-way delay), each subject
# once per condition, order balanced by a Williams Latin square. The simulated sonographer
# (issue 10) draws each subject's parameters from operator.subject_seed. Schema:
# scenarios/studies/README.md. Run: vhmmt study scenarios/studies/paper.yaml --out out/paper
name: paper
base: ../task_paper.yaml
seed: 2026
repetitions: 1
order: latin_square
set:
  operator.type: sonographer
  # one system for every subject, as in the paper: one hand-eye calibration, one pre-acquired
  # sweep and one patient model (per link condition), computed once and shared by the phase cache
  setup_seed: 2026
  # light cases: the metrics and operator_trace.tsv only; render one case again with
  # `vhmmt run OUT/cases/ID.yaml` (or `vhmmt video`) for its console video, after setting
  # output.video: true and teleop.rates.rgb_hz: 2 in it
  output.frames: false
  output.video: false
  output.lcm_log: false
  # no RGB stream: the simulated sonographer reads the preview, the live image and the 3D panel's
  # cloud (from the patient-model phase), never the camera panel, and with no console frames
  # written nobody else sees it; rendering it cost ~10 % of a case (same task results without it)
  teleop.rates.rgb_hz: 0
subjects:
  count: 15
  seed_key: operator.subject_seed
conditions:
  - {name: mmt_0, set: {teleop.mode: mmt, teleop.delay_s: 0.0}}
  - {name: mmt_500, set: {teleop.mode: mmt, teleop.delay_s: 0.5}}
  - {name: vhmmt_500, set: {teleop.mode: vhmmt, teleop.delay_s: 0.5}}
  - {name: mmt_1000, set: {teleop.mode: mmt, teleop.delay_s: 1.0}}
  - {name: vhmmt_1000, set: {teleop.mode: vhmmt, teleop.delay_s: 1.0}}
measures:
  - {name: time_finding_s, path: task.time_finding_s, label: "Vessel finding (s)"}
  - {name: time_sweeping_s, path: task.time_sweeping_s, label: "Sweeping (s)"}
  - {name: time_total_s, path: task.time_total_s, label: "Total (s)"}
  - {name: lateral_rmse_px, path: task.lateral_rmse_px, label: "Lateral RMSE (px)"}
  - {name: ecc_large_mean, path: task.ecc_large_mean, label: "Eccentricity, large vessel"}
  - {name: ecc_branch_mean, path: task.ecc_branch_mean, label: "Eccentricity, branch vessel"}
  - {name: ecc_large_sd, path: task.ecc_large_sd, label: "Eccentricity SD in sweep, large vessel"}
  - {name: ecc_branch_sd, path: task.ecc_branch_sd, label: "Eccentricity SD in sweep, branch vessel"}
  - {name: submovements, path: task.proxies.submovements, label: "Submovements"}
  - {name: waiting_time_s, path: task.proxies.waiting_time_s, label: "Waiting time (s)"}
  - {name: corrections, path: task.proxies.corrections, label: "Corrections"}
  - {name: completed, path: task.completed, label: "Task completed (1/0)"}
comparisons:
  - {name: "500 ms", a: mmt_500, b: vhmmt_500}
  - {name: "1000 ms", a: mmt_1000, b: vhmmt_1000}
  - {name: "VH-MMT 500 ms vs MMT 0 ms", a: mmt_0, b: vhmmt_500}
tables:
  - {name: table1_completion, title: "Table I: completion times (s)", layout: conditions,
     measures: [time_finding_s, time_sweeping_s, time_total_s]}
  - {name: table2_workload, title: "Table II (substitute): objective workload proxies", layout: conditions,
     measures: [submovements, waiting_time_s, corrections, completed]}
  - {name: table3_lateral, title: "Table III: lateral RMSE of vessel following (px)", layout: comparisons,
     measures: [lateral_rmse_px]}
  - {name: table4_eccentricity, title: "Table IV: vessel eccentricity during the sweeps", layout: comparisons,
     measures: [ecc_large_mean, ecc_branch_mean, ecc_large_sd, ecc_branch_sd]}
plot: {x: teleop.delay_s, series: teleop.mode}
paper: paper_reference.yaml
