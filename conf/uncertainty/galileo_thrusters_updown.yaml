# Illustrative tolerances for spacecraft=galileo_thrusters_updown: the kinds of galileo_thrusters for all
# four thrusters, and the timer of each burn. ASSUMPTIONS chosen to show the tool, not project values; 1-sigma.
name: galileo_thrusters_updown
description: thrust levels, alignment cones, centre of mass, inertias and burn timers of a spin-up, coast and despin (assumed)
dispersions:
  tilt_a: {dist: normal, scale: 2.9e-3}  # rad (0.17 deg): a 0.5 deg 3-sigma alignment cone
  azimuth_a: {dist: uniform, scale: 3.141592653589793}  # rad: the tilt in any direction
  tilt_b: {dist: normal, scale: 2.9e-3}
  azimuth_b: {dist: uniform, scale: 3.141592653589793}
  tilt_c: {dist: normal, scale: 2.9e-3}
  azimuth_c: {dist: uniform, scale: 3.141592653589793}
  tilt_d: {dist: normal, scale: 2.9e-3}
  azimuth_d: {dist: uniform, scale: 3.141592653589793}
  cg_x: {dist: normal, scale: 2.0e-3}  # m: one centre of mass in every phase
  cg_y: {dist: normal, scale: 2.0e-3}
  cg_z: {dist: normal, scale: 5.0e-3}
  duration_spin_up: {dist: normal, scale: 0.5}  # s: the burn timers
  duration_coast: {dist: normal, scale: 1.0}
  duration_despin: {dist: normal, scale: 0.5}
  wx0: {dist: normal, scale: 1.0e-3}  # rad/s, residual nutation before the spin-up
  wy0: {dist: normal, scale: 1.0e-3}
correlated:
  # one thrust level per couple (2 %), and a little imbalance between its two thrusters
  - names: [thrust_a, thrust_b]
    scale: [0.02, 0.02]
    relative: true
    correlation: [[1.0, 0.9], [0.9, 1.0]]
  - names: [thrust_c, thrust_d]
    scale: [0.02, 0.02]
    relative: true
    correlation: [[1.0, 0.9], [0.9, 1.0]]
  # mass properties estimated together: 1 % each, correlation 0.5 (as galileo_default)
  - names: [Ix, Iy, Iz]
    scale: [0.01, 0.01, 0.01]
    relative: true
    correlation: [[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]
