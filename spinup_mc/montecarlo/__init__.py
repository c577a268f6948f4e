"""The Monte Carlo job: chunks drawn (or read), propagated and written as Parquet parts, resumable
(``chunks.run_cases``); what a run keeps of its rows (``retention``) and the mergeable statistics
every shard keeps whatever that is (``statistics``, on disk ``statfiles``); shards of one run and its
manifest (``shards``); aggregation into summary, covariance, truth check, analysis and report
(``aggregation``, ``analyse``; a turn's paths of H on the sky, ``sky``); reading a run back and
re-creating chosen cases bit for bit (``rundir``).

Owns the run directory and everything in it. Receives ``settings.Settings``; may import every other
subpackage, and nothing imports it but the package's public API.
"""
