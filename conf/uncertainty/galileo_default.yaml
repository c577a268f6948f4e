# Illustrative dispersions for the Galileo spin-up. These sigmas are ASSUMPTIONS chosen to show
# the tool, not Galileo project values. All are 1-sigma.
name: galileo_default
description: illustrative 1-sigma dispersions (assumed, not project values)
dispersions:
  Mx: {dist: normal, scale: 0.2}  # N m, transverse torque from thrust misalignment
  My: {dist: normal, scale: 0.2}
  Mz: {dist: normal, scale: 0.02, relative: true}  # 2 % thrust level
  wx0: {dist: normal, scale: 1.0e-3}  # rad/s, residual nutation before the burn
  wy0: {dist: normal, scale: 1.0e-3}
  wz0: {dist: truncnormal, scale: 3.0e-3, low: -3, high: 3}  # rad/s
  t_f: {dist: normal, scale: 0.5}  # s, burn-time error
correlated:
  # mass properties estimated together: 1 % each, correlation 0.5
  - names: [Ix, Iy, Iz]
    scale: [0.01, 0.01, 0.01]
    relative: true
    correlation: [[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]
