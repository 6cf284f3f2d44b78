teleop:
  duration_s: 5
  delay_s: 0.5
  jitter_s: 0.01
  loss: 0.2
  burst: 4
  faults: {outage_rate_hz: 0.1, outage_min_s: 0.5, outage_max_s: 5, spike_rate_hz: 0.2, spike_delay_s: 0.3}
  sweep: {lines_y_m: [0.0], pass_duration_s: 2}
  operator_waypoints:
    - {t: 0, xyz: [0, 0, 0.02]}
    - {t: 2, xyz: [0, 0, 0]}
operator: {type: scripted}
