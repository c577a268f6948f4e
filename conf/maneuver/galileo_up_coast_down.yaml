# Spin-up, coast and despin as one case (an ILLUSTRATIVE plan, not Galileo's): up from 0.33 to 1.047 rad/s on
# thrusters a and b, 30 minutes at 10 rpm, down to 0.33 rad/s on c and d. Use with
# spacecraft=galileo_thrusters_updown uncertainty=galileo_thrusters_updown requirements=galileo_up_coast_down.
# Each burn's timer is set from the nominal (cutoff: timer); its dispersion is duration_<phase>.
name: galileo_up_coast_down
phases:
  - {name: spin_up, kind: final_spin, wz_final: 1.047, thrusters: [a, b]}
  - {name: coast, kind: coast, duration: 1800.0}
  - {name: despin, kind: final_spin, wz_final: 0.33, thrusters: [c, d]}
