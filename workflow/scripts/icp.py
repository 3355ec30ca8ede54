"""Snakemake shim for the icp stage: one shape's resumable patch d_ICP matrix."""

from partsym.pipeline import icp_matrix_job, log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
icp = snakemake.params.icp
icp_matrix_job(
    snakemake.input.cloud,
    snakemake.input.patches,
    snakemake.output.store,
    n_patches=icp["patches"],
    size=icp["size"],
    restarts=icp["restarts"],
    max_iter=icp["max_iter"],
    method=icp["method"],
    seed=icp["seed"],
    row_block=icp["row_block"],
    n_jobs=snakemake.threads,
    key=snakemake.params.key,
)
