# Re-aggregate a run directory, or summarise a multirun: `python pipelines/aggregate.py dir=...`
defaults:
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

dir: ???
compilation_cache:  # load the kernels compiled by earlier runs (the truth check, Jacobian, Sobol)
  enabled: true
  dir: null  # null: $XDG_CACHE_HOME/spinup_mc/jax (~/.cache/spinup_mc/jax)

hydra:
  run:
    dir: .
  output_subdir: null
