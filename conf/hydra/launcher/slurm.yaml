# SLURM through submitit: copy this file (e.g. to conf/hydra/launcher/mycluster.yaml), edit it, then
#   python pipelines/run_mc.py -m n_samples=10000000 shard.count=32 'shard.index=range(0,32)' hydra/launcher=mycluster
# Each shard is one task of a job array; its worker gives JAX one XLA CPU device per core of
# cpus_per_task (SLURM_CPUS_PER_TASK), or uses the GPU of gpus_per_task (install the `cuda` extra).
defaults:
  - submitit_slurm

partition: null  # your partition (sbatch --partition)
timeout_min: 60  # wall-clock limit of one shard job, minutes (sbatch --time)
cpus_per_task: 8  # cores per shard job
gpus_per_task: null  # e.g. 1 for a GPU per shard job
mem_gb: 16
array_parallelism: 64  # shard jobs running at once
setup: []  # shell lines run before the job, e.g. ["source /path/to/spinup_mc/.venv/bin/activate"]
submitit_folder: ${hydra.sweep.dir}/.submitit/%j  # job scripts and logs, on a shared filesystem
