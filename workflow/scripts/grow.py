"""Snakemake shim for the grow stage: verified symmetries to grown regions (JSON) per shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.detect_jobs import grow_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
options = dict(params=dict(snakemake.params.detect), n_jobs=snakemake.threads)
tasks = [
    BatchTask(sid, out, partial(grow_job, cloud, symmetries, out, **options))
    for sid, cloud, symmetries, out in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
