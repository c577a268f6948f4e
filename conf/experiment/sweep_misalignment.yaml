# @package _global_
# Sweep the misalignment torque level: `python pipelines/run_mc.py -m experiment=sweep_misalignment`
# then `python pipelines/aggregate.py dir=<the multirun directory>`.
defaults:
  - override /uncertainty: galileo_misalignment

spacecraft:
  torque_model: misalignment
n_samples: 20000
hydra:
  sweeper:
    params:
      uncertainty.dispersions.Mt.scale: 0.1,0.3,0.6
