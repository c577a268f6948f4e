# Illustrative pointing requirements for the Galileo spin-up (ASSUMED values, not project ones):
# "variable at most max (or at least min) in `probability` of cases with `confidence`".
name: galileo_pointing
description: H direction, nutation and final spin rate at the end of the spin-up (assumed)
entries:
  - {name: h_direction, variable: h_angle, max: 6.0e-3, probability: 0.9973, confidence: 0.95}  # rad
  - {name: nutation, variable: nutation, max: 7.0e-3, probability: 0.9973, confidence: 0.95}  # rad
  - {name: final_spin, variable: wz, min: 1.0, probability: 0.9973, confidence: 0.95}  # rad/s
