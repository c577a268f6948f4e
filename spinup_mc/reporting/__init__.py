"""What a run shows: ``report.md`` and its figures (``report``, ``analysis_sections``, a turn's path of
H on the sky ``sky``; the figures themselves, functions of plain arrays, ``figures``; Matplotlib, and
the process of its own that draws a report's figures, ``plotting``), Markdown tables, and the data
dictionary (``dictionary``: the unit and description of every column, written into the Parquet field
metadata of every file a run writes).

Owns presentation; computes no statistic. May import ``analysis`` and ``model``.
"""
