# The reverse maneuver: spin-down from 1.047 to 0.33 rad/s (use with spacecraft.wz0=1.047 spacecraft.Mz=-13.5)
name: galileo_spin_down
kind: final_spin
wz_final: 0.33
cutoff: timer
