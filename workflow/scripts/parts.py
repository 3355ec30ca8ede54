"""Snakemake shim for the annotate stage: one shape's part clouds and part d_ICP matrix."""

from partsym.pipeline import log_to_file, parts_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
parts_job(
    snakemake.params.shape,
    snakemake.output.store,
    points_per_part=snakemake.params.points_per_part,
    max_parts=snakemake.params.max_parts,
    seed=snakemake.params.seed,
    icp=snakemake.params.icp,
    n_jobs=snakemake.threads,
)
