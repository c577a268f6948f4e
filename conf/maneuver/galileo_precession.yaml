# A precession maneuver (ILLUSTRATIVE, not Galileo's): 80 pulses of the axial thruster p, one each revolution,
# each gated on the spin phase by a sun sensor, turn H by 20 deg. The target is commanded: the plan solves the
# nominal's pulse width and gate (fire_at) on the closed form so that the nominal's H lands on it.
# Use with spacecraft=galileo_precession uncertainty=galileo_precession requirements=galileo_precession
# (or experiment=galileo_precession).
name: galileo_precession
reference: [1.0, 0.0, 0.0]  # the sun's direction in the start frame: the sensor's and the azimuth's origin
target: {precession: 20.0, azimuth: 90.0}  # deg, from the start's H
phases:
  - {name: turn, kind: pulses, count: 80, every: 1, thrusters: [p]}
