# A 1 s variant of scenarios/demo.yaml for the study tests: the probe moves down towards the
# phantom (no contact yet), no frames, video or log.
name: demo_1s
duration_s: 1.0
seed: 1
models:
  urdf: models/panda/panda_probe.urdf
  phantom: models/phantom/branched_vessel.yaml
rates:
  physics_hz: 1000
  control_hz: 1000
  goal_hz: 100
  state_log_hz: 50
  ultrasound_hz: 0
  rgbd_hz: 0
  video_hz: 0
controller:
  type: algorithm1
goal:
  type: probe_waypoints
  waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.060], rpy: [0, 0, 1.5708]}
    - {t: 1.0, xyz: [-0.045, 0.010, 0.040], rpy: [0, 0, 1.5708]}
output:
  frames: false
  video: false
  lcm_log: false
