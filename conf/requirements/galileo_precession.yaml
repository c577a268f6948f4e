# Illustrative requirements of the precession maneuver (ASSUMED values, not project ones).
name: galileo_precession
description: H within its allowance of the commanded direction, and the nutation left, at the end (assumed)
entries:
  - {name: h_pointing, variable: h_error, max: 2.5e-2, probability: 0.9973, confidence: 0.95}  # rad (1.4 deg)
  - {name: nutation, variable: nutation, max: 1.0e-2, probability: 0.9973, confidence: 0.95}  # rad (0.57 deg)
