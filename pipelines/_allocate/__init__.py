"""Helpers of ``pipelines/allocate.py``: the allocation report and its figure."""
