"""Snakemake shim for the grow stage: verified symmetries to grown regions (JSON)."""

from partsym.detect_jobs import grow_job
from partsym.pipeline import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
grow_job(
    snakemake.input.cloud,
    snakemake.input.symmetries,
    snakemake.output.grown,
    params=dict(snakemake.params.detect),
    n_jobs=snakemake.threads,
)
