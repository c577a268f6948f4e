# Galileo's mass properties and spin (Table 1 of Longuski 1984) with one axial thruster for precession.
# The thruster is an ASSUMPTION chosen to show the pulse trains, not Galileo's: 10 N along -z at 1.5 m from
# the spin axis on body x, 0.8 m above the centre of mass, so its torque is (0, 15, 0) N m: transverse only.
name: galileo_precession
Ix: 2985.0
Iy: 2729.0
Iz: 4183.0
wx0: 0.0
wy0: 0.0
wz0: 0.33
torque_model: thrusters
cg: [0.0, 0.0, 0.0]
thrusters:
  - name: p
    position: [1.5, 0.0, 0.8]  # m
    direction: [0.0, 0.0, -1.0]  # axial
    thrust: 10.0  # N
