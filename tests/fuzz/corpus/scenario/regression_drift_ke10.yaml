# The drift experiment (scenarios/tuning/drift.yaml), Algorithm 1 with K_e = 10: descend, press
# to 15 N, slide along the vessel and back with orientation changes, hold still 3 s; drift is
# the final tangential probe-goal distance.
name: drift_ke10
duration_s: 16.0
seed: 3
rates: {goal_hz: 200, state_log_hz: 100, ultrasound_hz: 0, rgbd_hz: 0, video_hz: 0}
controller: {type: algorithm1, K_e: [10, 10, 10, 10, 10, 10, 10], friction_compensation_scale: 0.8}
goal:
  type: probe_waypoints
  waypoints:
    - {t: 0.0, xyz: [-0.050, 0.010, 0.040], rpy: [0, 0, 1.5708]}
    - {t: 1.5, xyz: [-0.050, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 3.0, xyz: [-0.050, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 6.0, xyz: [0.040, 0.010, -0.001], rpy: [0.15, 0, 1.5708], force_n: 15}
    - {t: 8.0, xyz: [0.040, -0.015, -0.001], rpy: [0, 0.1, 1.2], force_n: 15}
    - {t: 11.0, xyz: [-0.030, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 13.0, xyz: [-0.030, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
output: {frames: false, video: false, lcm_log: false}
