name: seed_models
models: {urdf: models/panda/panda_probe.urdf, phantom: models/phantom/branched_vessel.yaml}
robot: {initial_q: [0, 0, 0, -1.5708, 0, 1.5708, -0.7854], friction_scale: 1.0}
rates: {physics_hz: 2000, control_hz: 1000, goal_hz: 100, state_log_hz: 0}
controller: {type: cartesian_impedance, cartesian: {k_trans: 800}}
safety: {force_limit_n: 5, max_goal_jump_m: 0.1}
goal:
  waypoints:
    - {t: 0, xyz: [0, 0, 0.01]}
    - {t: 1, xyz: [0.01, 0, 0], rpy: [0, 0.1, 0], force_n: 4}
