# A burn of fixed duration (s); the final spin rate follows from Mz
name: fixed_burn
kind: duration
duration: 222.0
