size_m: [0.1, 0.1, 0.05]
pose_in_world: {xyz: [0.5, 0, 0.05]}
vessels:
  - {name: v, radius_m: 0.003, centerline: [[-0.05, 0, -0.02], [0.05, 0, -0.02]]}
