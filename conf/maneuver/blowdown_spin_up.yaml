# The Galileo spin-up as four burns of equal duration on a blowdown system whose thrust falls with the tank
# pressure (ILLUSTRATIVE scales 1.0, 0.93, 0.87, 0.81). Four burns of 61.54 s would end at 1.047 rad/s by
# eq. (4); the last is timed on the model's own spin (the spin to second order) and lasts 61.557 s, so the
# nominal ends at 1.047 rad/s. Works with spacecraft=galileo and spacecraft=galileo_thrusters (the same
# nominal torque).
name: blowdown_spin_up
phases:
  - {name: burn_1, kind: duration, duration: 61.54121268082485, thrust_scale: 1.0}
  - {name: burn_2, kind: duration, duration: 61.54121268082485, thrust_scale: 0.93}
  - {name: burn_3, kind: duration, duration: 61.54121268082485, thrust_scale: 0.87}
  - {name: burn_4, kind: final_spin, wz_final: 1.047, thrust_scale: 0.81}
