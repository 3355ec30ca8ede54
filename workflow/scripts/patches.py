"""Snakemake shim for the patches stage: each cloud of a batch to one patch store (or a failure record)."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.logs import log_to_file
from partsym.workflow.patch_jobs import patch_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
tasks = [
    BatchTask(sid, store, partial(patch_job, cloud, store, method=params.method,
                                  sizes=params.sizes, n_fps=params.n_fps, key=params.key))
    for sid, cloud, store in params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
