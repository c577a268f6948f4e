"""Helpers of ``pipelines/run_mc.py``: the structured-config schema Hydra checks at compose time
(also used by the other Monte Carlo commands), worker resources, the end-of-multirun callback."""
