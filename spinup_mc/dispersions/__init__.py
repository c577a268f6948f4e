"""The cases of a Monte Carlo run: the dispersion plan of the inputs (``sampling.make_plan``; a
maneuver's phases and the inputs they add, ``phases``), each
case's draw from ``(seed, case_id)`` alone, the inverse CDFs and variances the analysis uses, and
cases read from a Parquet or CSV file (``casefile``), validated before any work; the nominal's
timed burns and a pulse train aimed at its target, solved on the closed form (``timers``, ``targets``).

Owns what a case is. May import ``propagation`` (the nominal's solves) and ``model``.
"""
