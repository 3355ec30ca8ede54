"""Snakemake shim for the icp stage: the resumable patch d_ICP matrix of each shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.icp_jobs import icp_matrix_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
icp = snakemake.params.icp
# row_block only decides how often progress is saved: read from the config, not a
# rule param, so that changing it reruns nothing.
row_block = snakemake.config["icp"]["row_block"]
options = dict(n_patches=icp["patches"], size=icp["size"], restarts=icp["restarts"],
               max_iter=icp["max_iter"], method=icp["method"], seed=icp["seed"],
               row_block=row_block, n_jobs=snakemake.threads,
               key=snakemake.params.key)  # fmt: skip
# One shape at a time: each matrix already uses every thread of the job.
tasks = [
    BatchTask(s.sid, s.out, partial(icp_matrix_job, s.cloud, s.patches, s.out, **options))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
