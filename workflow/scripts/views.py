"""Snakemake shim for the views stage: SymCL view pairs of each training shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.keys import derive_seed
from partsym.workflow.logs import log_to_file
from partsym.workflow.patch_jobs import view_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
patches, views = snakemake.params.patches, snakemake.params.views
options = dict(method=patches["method"], sizes=patches["sizes"], counts=views["counts"],
               n_fps=patches["points_per_patch"], offset=views["offset"],
               anisotropic=views["anisotropic"], reflection=views["reflection"],
               key=snakemake.params.key)  # fmt: skip
tasks = [
    BatchTask(s.sid, s.out, partial(view_job, s.cloud, s.out,
                                    seed=derive_seed(views["seed"], s.sid), **options))
    for s in snakemake.params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
