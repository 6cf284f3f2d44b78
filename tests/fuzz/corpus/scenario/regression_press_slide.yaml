# The demo's contact phase without images: touch, press to 15 N over the large vessel, slide
# 9 cm along it, lift off. Press force, indentation (stiffness-sensitive), tangential tracking.
name: press_slide
duration_s: 10.0
seed: 1
rates: {ultrasound_hz: 0, rgbd_hz: 0, video_hz: 0}
goal:
  waypoints:
    - {t: 0.0, xyz: [-0.045, 0.010, 0.060], rpy: [0, 0, 1.5708]}
    - {t: 2.0, xyz: [-0.045, 0.010, 0.010], rpy: [0, 0, 1.5708]}
    - {t: 3.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 4.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 8.0, xyz: [0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}
    - {t: 9.0, xyz: [0.045, 0.010, 0.030], rpy: [0, 0, 1.5708]}
output: {frames: false, video: false, lcm_log: false}
