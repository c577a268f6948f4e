# Re-aggregate a run directory, or summarise a multirun: `python pipelines/aggregate.py dir=...`
defaults:
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

dir: ???

hydra:
  run:
    dir: .
  output_subdir: null
