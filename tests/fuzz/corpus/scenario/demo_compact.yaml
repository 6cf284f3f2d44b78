name: demo
duration_s: 10.0
seed: 1
models:
  urdf: models/panda/panda_probe.urdf
  phantom: models/phantom/branched_vessel.yaml
rates:
  physics_hz: 1000
  control_hz: 1000
  goal_hz: 100
  state_log_hz: 100
  ultrasound_hz: 10
  rgbd_hz: 2
  video_hz: 10
controller:
  type: algorithm1
  K_p: [600, 600, 600, 600, 250, 150, 50]
  K_d: [50, 50, 50, 50, 30, 25, 15]
  K_e: [10, 10, 10, 10, 10, 10, 10]
goal:
  type: probe_waypoints
  force_gain_m_per_ns: 0.002
  waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.060], rpy: [0, 0, 1.5708]}
    - {t: 2.0, xyz: [-0.045, 0.010, 0.010], rpy: [0, 0, 1.5708]}
    - {t: 3.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 4.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 8.0, xyz: [0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 9.0, xyz: [0.045, 0.010, 0.030], rpy: [0, 0, 1.5708]}
output:
  frames: true
  video: true
  lcm_log: true
  camera_width: 320
  camera_height: 240
