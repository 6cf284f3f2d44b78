name: b
size_m: [0.15, 0.1, 0.06]
pose_in_world: {xyz: [0.5, 0, 0.06], rpy: [0, 0, 0]}
vessels:
- {name: l, radius_m: 0.004, wall_thickness_m: 0.0006, compliance: 1, centerline: [[-0.075, 0.01, -0.02], [0, 0.01, -0.02], [0.075, 0.01, -0.021]]}
- {name: b, radius_m: 0.0022, centerline: [[0, 0.01, -0.02], [0.075, -0.025, -0.024]]}
tissue: {speed_of_sound_mps: 1540, attenuation_db_per_cm_mhz: 0.5, background_echo: 1, wall_echo: 3, lumen_echo: 0.02, vessel_compliance_pa: 100000}
contact: {stiffness_n_per_m: 6000, damping_ns_per_m: 80, friction: 0.3}
landmarks: {sweep_min_x_m: [-0.06, 0.06], view_switch_x_m: -0.03}
