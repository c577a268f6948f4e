"""Helpers of ``pipelines/rerun.py``: the trajectories of a rerun case and their figure."""
