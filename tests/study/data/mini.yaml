# A small, fast study for the tests: 3 subjects x 2 conditions over tests/study/data/demo_1s.yaml
# (about 1 s per case). Subject parameter: the robot's friction scale.
name: mini
base: demo_1s.yaml
seed: 7
repetitions: 1
order: latin_square
subjects:
  count: 3
  into: robot
  seed_key: ""
  params:
    - {key: friction_scale, dist: uniform, min: 0.8, max: 1.2}
conditions:
  - {name: slow, set: {controller.otg_limit_scale: 0.3}}
  - {name: fast, set: {controller.otg_limit_scale: 0.8}}
measures:
  - {name: tracking_rms_m, path: tracking_rms_m, label: "tracking RMS (m)"}
  - {name: final_error_m, path: final_error_m, label: "final error (m)"}
  - {name: ik_failures, path: ik_failures, label: "IK failures"}
comparisons:
  - {name: fast_vs_slow, a: slow, b: fast}
tables:
  - {name: table_conditions, title: "Tracking by condition", layout: conditions, measures: [tracking_rms_m, final_error_m]}
  - {name: table_comparisons, title: "Paired comparisons", layout: comparisons, measures: [tracking_rms_m, final_error_m]}
plot: {x: controller.otg_limit_scale, series: controller.type}
