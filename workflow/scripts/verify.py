"""Snakemake shim for the verify stage: clusters to ICP-verified symmetries (JSON) per shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.detect_jobs import verify_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
options = dict(params=dict(snakemake.params.verify), model=snakemake.wildcards.model,
               n_jobs=snakemake.threads)  # fmt: skip
tasks = [
    BatchTask(s.sid, s.out, partial(verify_job, s.cloud, s.patches, s.clusters, s.out, **options))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
