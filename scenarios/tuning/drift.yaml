# The paper's controller observation as an experiment: the same teleoperation trajectory, with
# contact, under (a) Cartesian impedance, (b) Algorithm 1 with drift compensation K_e > 0 and
# (c) Algorithm 1 with K_e = 0. Run: vhmmt tune scenarios/tuning/drift.yaml --out out/drift
base: teleop_trajectory.yaml
variants:
  - name: cartesian
    set:
      controller:
        type: cartesian_impedance
        friction_compensation_scale: 0.8     # the controller under-estimates friction by 20 %
        # normal stiffness: 15 N at 1.5 cm of goal depth (the default 300 N/m needs 5 cm; the guard
        # allows force_limit_n / k_trans_normal + the gel's compression, docs/safety.md)
        cartesian: {k_trans: 1000, k_trans_normal: 1000, k_rot: 50, k_rot_normal: 30}
      goal: {max_press_depth_m: 0.05}
  - name: alg1_Ke10
    set:
      controller: {type: algorithm1, K_e: [10, 10, 10, 10, 10, 10, 10], friction_compensation_scale: 0.8}
  - name: alg1_Ke0
    set:
      controller: {type: algorithm1, K_e: [0, 0, 0, 0, 0, 0, 0], friction_compensation_scale: 0.8}
