"""Snakemake shim for the patches stage: one cloud to one patch store (or a failure record)."""

from partsym.pipeline import log_to_file, patch_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
patch_job(
    snakemake.input.cloud,
    snakemake.output.store,
    method=snakemake.params.method,
    sizes=snakemake.params.sizes,
    n_fps=snakemake.params.n_fps,
    n_jobs=snakemake.threads,
    key=snakemake.params.key,
)
