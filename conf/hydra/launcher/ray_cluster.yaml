# Join a running Ray cluster (`ray start --head` on the head node, `ray start --address=HEAD:6379` on the others):
#   python pipelines/run_mc.py -m ... hydra/launcher=ray_cluster hydra.launcher.ray.init.address=HEAD:6379
# `hydra/launcher=ray` (the plugin's own config) starts a local instance instead. One job is one Ray
# task with `remote` resources; its worker gives JAX one XLA CPU device per CPU (or the GPU) granted.
defaults:
  - ray

ray:
  init:
    address: auto  # or HEAD:6379 / ray://HEAD:10001
    object_store_memory: null  # the cluster's own (a local instance gets the plugin's small default)
  remote:
    num_cpus: 1  # cores per shard job
    num_gpus: 0  # GPUs per shard job (install the `cuda` extra)
