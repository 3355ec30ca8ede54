"""Snakemake shim: ground-truth part groups of each shape of a batch at its category's delta_sym."""

from functools import partial

from partsym.workflow.annotate_jobs import gt_job
from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
delta = snakemake.input.delta[0]
tasks = [
    BatchTask(sid, record, partial(gt_job, parts, delta, record, sid=sid,
                                   category=params.category))
    for sid, parts, record in params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks)
