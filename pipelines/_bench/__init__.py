"""Helpers of ``pipelines/bench.py``: one module per benchmark section, the case sets, timing and the report."""
