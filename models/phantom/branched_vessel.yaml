# Branched two-vessel gel phantom, after the paper's commercial training block.
# The paper does not publish the block's dimensions: every number here is an assumption
# (docs/facts.md, "The phantom and the task"). Read by sim::PhantomSpec (scene, contact and the
# ultrasound simulator). Units: m, s, N, dB. Every key of tissue:, contact: and landmarks: may
# be left out; its default is the value written here (sim/phantom.hpp).
#
# Phantom frame p: origin at the centre of the top (scanning) surface, x along the long axis,
# z up out of the gel, so depth below the surface is -z.
name: branched_two_vessel
size_m: [0.150, 0.100, 0.060]          # x, y, z extent of the block
# pose_in_world: no corner of the block may lie below the board (world z = 0), and the top face
# may tilt at most 45 deg from level (both are load errors)
pose_in_world:                           # wTp: where the top surface centre sits
  xyz: [0.50, 0.00, 0.060]               # the block rests on the board (z = 0)
  rpy: [0.0, 0.0, 0.0]
# vessels: unique names; each stays below the top surface (centreline depth > radius + wall: the
# scanning surface has no opening) and its centreline inside the block (it may leave by a side)
vessels:
  - name: large
    radius_m: 0.0040                     # ~8 mm across
    wall_thickness_m: 0.0006
    compliance: 1.0                      # 1 = vein-like (flattens), 0 = rigid
    centerline:                          # polyline in p, m
      - [-0.075, 0.010, -0.020]
      - [0.000, 0.010, -0.020]
      - [0.075, 0.010, -0.021]
  - name: branch
    radius_m: 0.0022                     # ~4.5 mm across
    wall_thickness_m: 0.0005
    compliance: 1.0
    centerline:                          # leaves the large vessel at x = 0 at ~25 degrees
      - [0.000, 0.010, -0.020]
      - [0.075, -0.025, -0.024]
tissue:
  speed_of_sound_mps: 1540.0
  attenuation_db_per_cm_mhz: 0.5         # gel background
  background_echo: 1.0                   # relative backscatter amplitude, > 0 (the B-mode gain is set relative to it)
  wall_echo: 3.0
  lumen_echo: 0.02                       # anechoic
  vessel_compliance_pa: 100000.0         # pressure that halves a compliance-1 vessel's minor axis (paper: e ~0.1-0.25 in sweeps)
contact:
  stiffness_n_per_m: 6000.0              # full-face normal stiffness: ~4 mm at 25 N
  damping_ns_per_m: 80.0
  friction: 0.30                         # Coulomb coefficient, gel on a gelled probe face
landmarks:
  sweep_min_x_m: [-0.060, 0.060]         # the board line: sweeps must at least span this x range
  view_switch_x_m: -0.030                # ArUco marker edge: longitudinal views left of this x
