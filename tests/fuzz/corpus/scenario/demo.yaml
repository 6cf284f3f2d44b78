# The default scenario of the README's main job: the probe comes down onto the phantom, presses
# to 15 N over the large vessel and slides along it, then lifts off. Lockstep, deterministic.
# Schema and every default: scenarios/README.md.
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
  type: algorithm1               # the paper's Algorithm 1 (joint impedance, OTG, drift compensation)
  K_p: [600, 600, 600, 600, 250, 150, 50]
  K_d: [50, 50, 50, 50, 30, 25, 15]
  K_e: [10, 10, 10, 10, 10, 10, 10]
goal:
  type: probe_waypoints          # probe-face pose in the phantom frame (top-surface centre, z up)
  force_gain_m_per_ns: 0.002
  waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.060], rpy: [0, 0, 1.5708]}   # above, transverse to the vessel
    - {t: 2.0, xyz: [-0.045, 0.010, 0.010], rpy: [0, 0, 1.5708]}
    - {t: 3.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}   # touch, press
    - {t: 4.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 8.0, xyz: [0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}    # slide along it
    - {t: 9.0, xyz: [0.045, 0.010, 0.030], rpy: [0, 0, 1.5708]}                  # lift off
output:
  frames: true
  video: true
  lcm_log: true
  camera_width: 320
  camera_height: 240
