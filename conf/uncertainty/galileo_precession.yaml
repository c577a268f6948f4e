# Illustrative errors of the precession maneuver (ASSUMPTIONS, not Galileo project values), all 1-sigma
# (uniform: the half width); `*_noise_turn` and `jitter_turn` are drawn for each pulse anew (model.noise).
name: galileo_precession
description: thrust, pulse width, trigger, thruster alignment, centre of mass and inertias (assumed)
dispersions:
  thrust_p: {dist: normal, scale: 0.01, relative: true}  # N: the thrust level (calibrated in flight), common to every pulse
  width_turn: {dist: normal, scale: 2.0e-3}  # s: the pulse width's bias (valve timing), common to every pulse
  fire_at_turn: {dist: normal, scale: 5.0e-3}  # rad (0.29 deg): the trigger's bias (sun sensor, gate timing)
  width_noise_turn: {dist: normal, scale: 2.0e-3}  # s: each pulse's own width error (valve), drawn per pulse
  thrust_noise_turn: {dist: normal, scale: 0.01}  # each pulse's own thrust error, a fraction (1 %)
  jitter_turn: {dist: uniform, scale: 5.0e-3}  # s: each pulse's trigger delay (sensor sampling), drawn per pulse
  tilt_p: {dist: normal, scale: 2.9e-3}  # rad: a 0.5 deg 3-sigma alignment cone
  azimuth_p: {dist: uniform, scale: 3.141592653589793}
  cg_x: {dist: normal, scale: 2.0e-3}  # m
  cg_y: {dist: normal, scale: 2.0e-3}
  cg_z: {dist: normal, scale: 5.0e-3}
correlated:
  - names: [Ix, Iy, Iz]
    scale: [0.01, 0.01, 0.01]
    relative: true
    correlation: [[1.0, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 1.0]]
