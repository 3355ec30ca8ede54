"""Snakemake shim for the ICP oracle's cluster stage: HDBSCAN on a patch d_ICP matrix."""

from partsym.detect_jobs import oracle_cluster_job
from partsym.pipeline import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
oracle = snakemake.params.oracle
oracle_cluster_job(
    snakemake.input.cloud,
    snakemake.input.patches,
    snakemake.output.clusters,
    hdbscan=dict(snakemake.params.hdbscan),
    n_patches=oracle["patches"],
    size=oracle["size"],
    icp=dict(oracle["icp"]),
    n_jobs=snakemake.threads,
)
