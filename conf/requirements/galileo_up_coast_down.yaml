# Illustrative requirements for maneuver=galileo_up_coast_down (ASSUMED values, not project ones): the spin-up's
# end (the event at 10 rpm) and the despin's end in one verdict table.
name: galileo_up_coast_down
description: H direction and nutation at the end of the spin-up and of the despin (assumed)
entries:
  - {name: event_h_direction, variable: h_angle_at_spin_up, max: 8.0e-3, probability: 0.9973, confidence: 0.95}  # rad
  - {name: event_nutation, variable: nutation_at_spin_up, max: 8.0e-3, probability: 0.9973, confidence: 0.95}  # rad
  - {name: final_h_direction, variable: h_angle, max: 1.2e-2, probability: 0.9973, confidence: 0.95}  # rad
  - {name: final_nutation, variable: nutation, max: 3.0e-2, probability: 0.9973, confidence: 0.95}  # rad
