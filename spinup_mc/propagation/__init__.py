"""Propagation of many cases: a maneuver chained on the host (``chain``) from a fixed set of segment
programs (``segments``: far, core, coast, truth, outputs, and a pulse train's gate, pulse and whole
train), shared by every phase and layout; their
split over devices and steps (``batching``), bucketed shapes (``buckets``), the DataFrame API
(``final_state``, ``trajectory``, ``h_path``), ``method="auto"``, the persistent compilation cache, the programs
traced once per machine (``programs``) and the fused array kernels (``kernels.propagate``).

Owns how cases are evaluated, not what they are. May import ``model`` only.
"""
