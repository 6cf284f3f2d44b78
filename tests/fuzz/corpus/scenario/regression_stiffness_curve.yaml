# Probe stiffness_curve (regress/probes.hpp): Algorithm 1's joint impedance (these K_p, K_d)
# presses the probe flat onto the gel at goal depths 4..20 mm; contact force from the joint
# torques and indentation per depth; fitted stiffness. Scenario keys used: models, controller
# gains, phantom.contact_stiffness_n_per_m.
name: stiffness_curve
controller: {type: algorithm1, K_p: [600, 600, 600, 600, 250, 150, 50], K_d: [50, 50, 50, 50, 30, 25, 15]}
goal:
  waypoints:
    - {t: 0.0, xyz: [-0.03, -0.03, 0.002], rpy: [0, 0, 0]}
