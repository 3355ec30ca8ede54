"""Snakemake shim for the sample stage: each shape of a batch to one cloud (or a failure record)."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.data_jobs import sample_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
tasks = [
    BatchTask(sid, cloud, partial(sample_job, shape, cloud, points=params.points,
                                  centres=params.centres, seed=seed))
    for sid, shape, cloud, seed in params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
