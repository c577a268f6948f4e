# Transverse torque as a thrust misalignment: magnitude Mt and direction theta (needs
# spacecraft.torque_model=misalignment). Illustrative assumptions, 1-sigma.
name: galileo_misalignment
description: misalignment torque magnitude and direction, inertias 1 % (assumed)
dispersions:
  Mt: {dist: lognormal, scale: 0.3}  # median = nominal 1.95 N m, std of ln Mt
  theta: {dist: uniform, scale: 3.141592653589793}  # any direction
  Mz: {dist: normal, scale: 0.02, relative: true}
  Ix: {dist: normal, scale: 0.01, relative: true}
  Iy: {dist: normal, scale: 0.01, relative: true}
  Iz: {dist: normal, scale: 0.01, relative: true}
