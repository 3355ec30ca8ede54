"""Snakemake shim for the annotate stage: part clouds and part d_ICP of each shape of a batch."""

from functools import partial

from partsym.workflow.annotate_jobs import parts_job
from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
options = dict(points_per_part=params.points_per_part, max_parts=params.max_parts,
               icp=params.icp, n_jobs=snakemake.threads)  # fmt: skip
# One shape at a time: each part matrix already uses every thread of the job.
tasks = [
    BatchTask(sid, store, partial(parts_job, shape, store, seed=seed, **options))
    for sid, shape, store, seed in params.shapes
]
run_batch(snakemake.output.manifest, tasks)
