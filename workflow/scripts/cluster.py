"""Snakemake shim for the cluster stage: embeddings to HDBSCAN labels (Parquet)."""

from partsym.detect_jobs import cluster_job
from partsym.pipeline import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
cluster_job(
    snakemake.input.embed,
    snakemake.input.patches,
    snakemake.output.clusters,
    hdbscan=dict(snakemake.params.hdbscan),
)
