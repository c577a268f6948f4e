# Spin-up from 0.33 to 1.047 rad/s (Table 1); the burn time follows from the nominal (~222 s)
name: galileo_spin_up
kind: final_spin
wz_final: 1.047
cutoff: timer
