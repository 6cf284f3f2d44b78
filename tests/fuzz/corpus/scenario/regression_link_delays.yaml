# Probe link_delay: 10,000 goal-sized messages at 200 Hz through the link model with the
# teleop section's delay (500 ms), jitter (+-20 ms uniform) and loss (5 %).
name: link_delays
seed: 7
teleop:
  delay_s: 0.5
  jitter_s: 0.02
  loss: 0.05
  operator_waypoints:
    - {t: 0.0, xyz: [0.0, 0.0, 0.02], rpy: [0, 0, 0]}
