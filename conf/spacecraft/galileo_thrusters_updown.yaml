# galileo_thrusters (the spin-up couple a, b) plus a despin couple c, d: the reverse couple, turned
# 90 deg about the spin axis. The layout is an ASSUMPTION chosen to show a maneuver sequence, not Galileo's.
# Nominal torques: a + b (1 to 1e-12) = (-1.253, -1.494, 13.5) N m; c + d = (-1.494, 1.253, -13.5) N m.
name: galileo_thrusters_updown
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
  - name: c
    position: [1.1492995327983697, -0.9639038250310293, -0.21665370331589956]
    direction: [-0.6426025500206862, -0.7661996885322465, 0.0]
    thrust: 4.5
  - name: d
    position: [-1.1492995327983697, 0.9639038250310293, 0.21665370331589956]
    direction: [0.6426025500206862, 0.7661996885322465, 0.0]
    thrust: 4.5
