"""Snakemake shim: ground-truth part groups of each shape of a batch at its category's delta_sym."""

from functools import partial

from partsym.workflow.annotate_jobs import gt_job
from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
category = snakemake.params.category
delta = snakemake.input.delta[0]
tasks = [
    BatchTask(s.sid, s.out, partial(gt_job, s.parts, delta, s.out, sid=s.sid, category=category))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
