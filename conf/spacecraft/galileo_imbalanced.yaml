# Galileo's Table 1 moments with products of inertia: the principal axes tilted from the body axes
# (where the thrusters and the sensors are) as spin balancing leaves them. The products are
# ILLUSTRATIVE, not Galileo values: Ixz and Iyz of a residual 0.3 deg tilt of the principal z axis
# (principal_tilt = 5.22e-3 rad), Ixy turning the transverse principal axes by 2.2 deg.
# J = [[Ix, Ixy, Ixz], [Ixy, Iy, Iyz], [Ixz, Iyz, Iz]] in the body frame (a product of inertia
# P_xy = int x y dm enters as Ixy = -P_xy).
defaults:
  - galileo
  - _self_

name: galileo_imbalanced
Ixy: 10.0   # kg m^2
Ixz: 4.2
Iyz: -5.7
