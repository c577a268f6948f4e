"""Helpers of ``pipelines/run_mc.py``: worker resources, the end-of-multirun callback."""
