"""Snakemake shim for the verify stage: clusters to ICP-verified symmetries (JSON)."""

from partsym.detect_jobs import verify_job
from partsym.pipeline import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
verify_job(
    snakemake.input.cloud,
    snakemake.input.patches,
    snakemake.input.clusters,
    snakemake.output.symmetries,
    params=dict(snakemake.params.detect),
    model=snakemake.wildcards.model,
    n_jobs=snakemake.threads,
)
