"""Propagation of many cases: the jit/vmap array kernels (``kernels.propagate``), their split over
devices and steps (``batching``), bucketed shapes per layout (``buckets``), the DataFrame API
(``final_state``, ``trajectory``), ``method="auto"`` and the persistent compilation cache.

Owns how cases are evaluated, not what they are. May import ``model`` only.
"""
