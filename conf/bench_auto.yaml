# Cost of method=auto against method=analytic, in one process: `python pipelines/bench_auto.py`
#   python pipelines/bench_auto.py n_samples=2000 repeats=1 out_dir=/tmp/bench_auto   # seconds
n_samples: 100000
chunk_size: 16384
repeats: 3  # timed runs per (set, method), after one warm-up run each; the median is reported
wide_scale: 0.014  # rad/s, 1-sigma wx0 and wy0 of the "wide" set: about 10 % of cases outside the limits
out_dir: results/bench_auto  # relative to the repository root unless absolute

hydra:
  run:
    dir: outputs/bench_auto/${now:%Y-%m-%d_%H-%M-%S}
