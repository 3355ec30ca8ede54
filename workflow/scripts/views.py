"""Snakemake shim for the views stage: SymCL view pairs of each training shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.logs import log_to_file
from partsym.workflow.patch_jobs import view_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
options = dict(method=params.method, sizes=params.sizes, counts=params.counts,
               n_fps=params.n_fps, offset=params.offset, anisotropic=params.anisotropic,
               reflection=params.reflection, key=params.key)  # fmt: skip
tasks = [
    BatchTask(sid, store, partial(view_job, cloud, store, seed=seed, **options))
    for sid, cloud, store, seed in params.shapes
]
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
