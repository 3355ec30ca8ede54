"""Snakemake shim for the patches stage: each cloud of a batch to one patch store (or a failure record)."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.logs import log_to_file
from partsym.workflow.patch_jobs import patch_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
patches = snakemake.params.patches
options = dict(method=patches["method"], sizes=patches["sizes"],
               n_fps=patches["points_per_patch"], key=snakemake.params.key)  # fmt: skip
tasks = [
    BatchTask(s.sid, s.out, partial(patch_job, s.cloud, s.out, **options))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
