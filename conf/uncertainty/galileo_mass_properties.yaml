# The default Galileo dispersions and the balance: products of inertia known to a 1-sigma of the
# size of the residual 0.3 deg tilt (spacecraft=galileo_imbalanced). ASSUMED, not project values.
defaults:
  - galileo_default
  - _self_

name: galileo_mass_properties
description: illustrative 1-sigma dispersions with the products of inertia (assumed, not project values)
dispersions:
  Ixy: {dist: normal, scale: 10.0}  # kg m^2
  Ixz: {dist: normal, scale: 5.0}   # 5 kg m^2 on Iz - Ix = 1198 kg m^2: 0.24 deg of tilt
  Iyz: {dist: normal, scale: 5.0}
