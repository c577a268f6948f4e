# Illustrative tolerances for spacecraft=galileo_thrusters, in the engineers' terms. These are ASSUMPTIONS
# chosen to show the tool, not Galileo project values. All are 1-sigma.
name: galileo_thrusters
description: thrust level, alignment cone, centre-of-mass offset and inertias (assumed, not project values)
dispersions:
  tilt_a: {dist: normal, scale: 2.9e-3}  # rad (0.17 deg): a 0.5 deg 3-sigma alignment cone
  azimuth_a: {dist: uniform, scale: 3.141592653589793}  # rad: the tilt in any direction
  tilt_b: {dist: normal, scale: 2.9e-3}
  azimuth_b: {dist: uniform, scale: 3.141592653589793}
  cg_x: {dist: normal, scale: 2.0e-3}  # m: the centre of mass known to 2 mm across, 5 mm along the spin axis
  cg_y: {dist: normal, scale: 2.0e-3}
  cg_z: {dist: normal, scale: 5.0e-3}
correlated:
  # one thrust level shared by both thrusters (2 %), and a little imbalance between them
  - names: [thrust_a, thrust_b]
    scale: [0.02, 0.02]
    relative: true
    correlation: [[1.0, 0.9], [0.9, 1.0]]
  # mass properties estimated together: 1 % each, correlation 0.5 (as galileo_default)
  - names: [Ix, Iy, Iz]
    scale: [0.01, 0.01, 0.01]
    relative: true
    correlation: [[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]
