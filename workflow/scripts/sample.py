"""Snakemake shim for the sample stage: each shape of a batch to one cloud (or a failure record)."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.data_jobs import sample_job
from partsym.workflow.keys import derive_seed
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
sample = snakemake.params.sample
tasks = [
    BatchTask(s.sid, s.out, partial(sample_job, s.shape, s.out, points=sample["points"],
                                    centres=sample["centres"],
                                    seed=derive_seed(sample["seed"], s.sid)))
    for s in snakemake.params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
