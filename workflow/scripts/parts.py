"""Snakemake shim for the annotate stage: part clouds and part d_ICP of each shape of a batch."""

from functools import partial

from partsym.workflow.annotate_jobs import parts_job
from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.keys import derive_seed
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
parts = snakemake.params.parts
options = dict(points_per_part=parts["points_per_part"], max_parts=parts["max_parts"],
               icp=parts["icp"], n_jobs=snakemake.threads)  # fmt: skip
# One shape at a time: each part matrix already uses every thread of the job.
tasks = [
    BatchTask(s.sid, s.out, partial(parts_job, s.shape, s.out,
                                    seed=derive_seed(parts["seed"], s.sid), **options))
    for s in snakemake.params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks)
