"""Propagation of many cases: the jit/vmap array kernels (``kernels.propagate``), their split over
devices and steps (``batching``), bucketed shapes per layout (``buckets``), the DataFrame API
(``final_state``, ``trajectory``), ``method="auto"``, the persistent compilation cache, and the
kernels' programs traced once per machine (``programs``).

Owns how cases are evaluated, not what they are. May import ``model`` only.
"""
