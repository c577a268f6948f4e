# Galileo (Table 1 of Longuski 1984) with its torque from two spin-up thrusters instead of given torques.
# The layout is an ASSUMPTION chosen to show the thruster model, not Galileo's: a couple of tangential
# thrusters of 4.5 N on opposite sides at radius 1.5 m, at azimuth -129.9862 deg from body x, whose
# heights differ by 0.43331 m. Their nominal torque is Table 1's (Mx, My, Mz) = (-1.253, -1.494, 13.5) N m to 1e-12:
# Mz = 2 F R, and the height offset tilts the couple by (Mx, My) = F dz (cos, sin)(azimuth).
name: galileo_thrusters
Ix: 2985.0
Iy: 2729.0
Iz: 4183.0
wx0: 0.0
wy0: 0.0
wz0: 0.33
torque_model: thrusters
cg: [0.0, 0.0, 0.0]  # m, body frame (the nominal centre of mass)
thrusters:
  - name: a
    position: [-0.9639038250310293, -1.1492995327983697, -0.21665370331589956]  # m
    direction: [0.7661996885322465, -0.6426025500206862, 0.0]  # tangential
    thrust: 4.5  # N
  - name: b
    position: [0.9639038250310293, 1.1492995327983697, 0.21665370331589956]
    direction: [-0.7661996885322465, 0.6426025500206862, 0.0]
    thrust: 4.5
