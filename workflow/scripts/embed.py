"""Snakemake shim for the embed stage: every patch of one shape to a (C*S, d) .npy."""

from partsym.detect_jobs import embed_job
from partsym.pipeline import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
embed_job(
    snakemake.input.cloud,
    snakemake.input.patches,
    snakemake.output.embed,
    model=snakemake.params.model,
    batch_size=snakemake.params.batch_size,
)
