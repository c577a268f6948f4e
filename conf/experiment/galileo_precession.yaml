# @package _global_
# The precession example: `python pipelines/run_mc.py experiment=galileo_precession`
defaults:
  - override /spacecraft: galileo_precession
  - override /maneuver: galileo_precession
  - override /uncertainty: galileo_precession
  - override /requirements: galileo_precession
n_samples: 2000
chunk_size: 1024  # a train costs per pulse: the linearisation's and the Sobol samples' points pad to a chunk
analysis:
  sobol:
    n_base: 64
truth_check:
  n_cases: 20
