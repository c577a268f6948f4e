# The Galileo spin-up as four burns of equal duration on a blowdown system whose thrust falls with the tank
# pressure (ILLUSTRATIVE scales 1.0, 0.93, 0.87, 0.81). The durations (61.54 s each) make the nominal end at
# 1.047 rad/s: the last burn is timed from the nominal to reach it. Works with spacecraft=galileo and
# spacecraft=galileo_thrusters (the same nominal torque).
name: blowdown_spin_up
phases:
  - {name: burn_1, kind: duration, duration: 61.54121268082485, thrust_scale: 1.0}
  - {name: burn_2, kind: duration, duration: 61.54121268082485, thrust_scale: 0.93}
  - {name: burn_3, kind: duration, duration: 61.54121268082485, thrust_scale: 0.87}
  - {name: burn_4, kind: final_spin, wz_final: 1.047, thrust_scale: 0.81}
