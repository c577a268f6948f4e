# @package _global_
# A few hundred cases: about 12 s on an empty cache, 6 s warm (2 cores). `python pipelines/run_mc.py experiment=ci_smoke`
n_samples: 300
chunk_size: 128
checkpoints: 2
truth_check:
  n_cases: 16
progress: false
analysis:
  sobol:
    n_base: 32  # 320 cases
    num_resamples: 20
