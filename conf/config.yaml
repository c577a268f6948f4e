# spinup_mc Monte Carlo: `python pipelines/run_mc.py n_samples=200000 seed=7`
defaults:
  - mc_schema
  - spacecraft: galileo
  - maneuver: galileo_spin_up
  - uncertainty: galileo_default
  - requirements: galileo_pointing
  - _self_
  - experiment: null

n_samples: 10000
seed: 0
chunk_size: 16384
method: auto  # closed form; the numerical truth for cases outside the validity limits
checkpoints: 8
max_rejected_fraction: 0.05
max_truth_fraction: 0.05
truth_check:
  n_cases: 200
  rtol: 1.0e-10
analysis:
  linear: true  # linear covariance and error budget (the Jacobian at the nominal by central differences)
  linear_tolerance: 0.1  # the linearisation holds where std_linear / std is in [0.9, 1.1]
  sobol:
    n_base: 4096  # SALib Sobol indices from n_base * (sources + 2) cases (power of 2); 0 = off
retention:    # what a run keeps of its rows; its statistics (and verdicts) are exact in every mode
  rows: all           # all | sample | none (1e8+ cases: none keeps megabytes, see docs/monte-carlo.md)
  sample_size: 10000  # rows=sample: the cases kept, chosen from the seed, for the plots and the truth check
  worst: 100          # per output, the ids and values of the largest and smallest cases (rerun.py worst=)
  quantile_accuracy: 1.0e-3  # rows=sample|none: percentiles within this relative distance of the exact ones
shard:        # shard `index` of `count` computes chunks c with c % count == index (see README "Scaling out")
  index: 0
  count: 1
stopping:     # fixed: n_samples cases; decided: stop at the first look (n_min x 2^k cases) where every requirement
  rule: fixed #   is pass or fail, each look at the confidence alpha / K (docs/monte-carlo.md "Stopping when decided")
  n_min: 10000       # the first look, rounded up to whole chunks
  precision: {}      # '+stopping.precision={h_angle.std:0.01}': decided also waits for these relative errors
gate: none    # none | fail | undecided: exit status 3 after writing everything if a verdict is fail (undecided: or undecided)
run_dir: null  # null: Hydra's job dir; for shard.count > 1 in a multirun, ${hydra.sweep.dir}
compilation_cache:   # JAX's persistent compilation cache: kernels compiled once per machine
  enabled: true
  dir: null          # null: $XDG_CACHE_HOME/spinup_mc/jax (~/.cache/spinup_mc/jax)

hydra:
  callbacks:
    aggregate:  # when a multirun ends: aggregate the sharded run, or write sweep_summary.parquet
      _target_: _run_mc.callbacks.AggregateWhenDone
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
