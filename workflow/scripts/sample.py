"""Snakemake shim for the sample stage: one shape to one cloud (or a failure record)."""

from partsym.pipeline import log_to_file, sample_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
sample_job(
    snakemake.params.shape,
    snakemake.output.cloud,
    points=snakemake.params.points,
    centres=snakemake.params.centres,
    seed=snakemake.params.seed,
)
