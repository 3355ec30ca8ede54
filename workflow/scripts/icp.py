"""Snakemake shim for the icp stage: the resumable patch d_ICP matrix of each shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.icp_jobs import icp_matrix_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
icp = snakemake.params.icp
options = dict(n_patches=icp["patches"], size=icp["size"], restarts=icp["restarts"],
               max_iter=icp["max_iter"], method=icp["method"], seed=icp["seed"],
               row_block=icp["row_block"], n_jobs=snakemake.threads,
               key=snakemake.params.key)  # fmt: skip
# One shape at a time: each matrix already uses every thread of the job.
tasks = [
    BatchTask(sid, store, partial(icp_matrix_job, cloud, patches, store, **options))
    for sid, cloud, patches, store in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
