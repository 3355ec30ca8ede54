"""Orchestration: what the Snakemake rules call, usable without Snakemake.

:mod:`.keys` (cache keys and seeds), :mod:`.batches` (batch jobs and their
journal), :mod:`.runner` (one job, failure policy), :mod:`.logs`, one module of
jobs per stage family (:mod:`.data_jobs`, :mod:`.patch_jobs`, :mod:`.icp_jobs`,
:mod:`.annotate_jobs`, :mod:`.detect_jobs`, :mod:`.bench_jobs`) and the status
tables (:mod:`.status`). One function per workflow job, called by a shim in
``workflow/scripts/``: each writes its declared output atomically, and a shape that
cannot be processed becomes a failure record instead of stopping the run.
"""
