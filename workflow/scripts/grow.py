"""Snakemake shim for the grow stage: verified symmetries to grown regions (JSON) per shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.detect_jobs import grow_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
options = dict(params=dict(snakemake.params.grow), n_jobs=snakemake.threads)
tasks = [
    BatchTask(s.sid, s.out, partial(grow_job, s.cloud, s.symmetries, s.out, **options))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
