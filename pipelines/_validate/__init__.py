"""Helpers of ``pipelines/validate.py``: accuracy table, figures, validity regions, README text."""
