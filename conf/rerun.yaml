# Rerun chosen cases of a run with the closed form and the numerical truth over time:
#   python pipelines/rerun.py dir=RUN_DIR case_ids=[3,17]
#   python pipelines/rerun.py dir=RUN_DIR worst=10 by=h_angle
defaults:
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

dir: ???
case_ids: []  # these cases, or
worst: null  # the `worst` cases with the largest |by|
by: h_angle  # any numeric output column of the parts
points: 401  # times from 0 to t_f in the trajectories
rtol: 1.0e-10  # of the numerical truth
compilation_cache:  # load the kernels compiled by earlier runs (the truth check, Jacobian, Sobol)
  enabled: true
  dir: null  # null: $XDG_CACHE_HOME/spinup_mc/jax (~/.cache/spinup_mc/jax)

hydra:
  run:
    dir: .
  output_subdir: null
