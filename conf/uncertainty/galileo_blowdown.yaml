# galileo_default for maneuver=blowdown_spin_up: the same illustrative 1-sigma dispersions (ASSUMED, not project
# values), with the burn-time error on each burn's timer and a thrust level that falls a little less or more
# than planned in each burn.
name: galileo_blowdown
description: illustrative 1-sigma dispersions of a four-burn blowdown spin-up (assumed, not project values)
dispersions:
  Mx: {dist: normal, scale: 0.2}  # N m, transverse torque from thrust misalignment (the same thrusters in every burn)
  My: {dist: normal, scale: 0.2}
  Mz: {dist: normal, scale: 0.02, relative: true}  # 2 % thrust level
  thrust_scale_burn_2: {dist: normal, scale: 0.01}  # the blowdown curve known to 1 %
  thrust_scale_burn_3: {dist: normal, scale: 0.01}
  thrust_scale_burn_4: {dist: normal, scale: 0.01}
  wx0: {dist: normal, scale: 1.0e-3}  # rad/s, residual nutation before the burn
  wy0: {dist: normal, scale: 1.0e-3}
  wz0: {dist: truncnormal, scale: 3.0e-3, low: -3, high: 3}  # rad/s
  duration_burn_1: {dist: normal, scale: 0.25}  # s, timer errors
  duration_burn_2: {dist: normal, scale: 0.25}
  duration_burn_3: {dist: normal, scale: 0.25}
  duration_burn_4: {dist: normal, scale: 0.25}
correlated:
  - names: [Ix, Iy, Iz]
    scale: [0.01, 0.01, 0.01]
    relative: true
    correlation: [[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]
