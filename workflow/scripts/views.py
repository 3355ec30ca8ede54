"""Snakemake shim for the views stage: SymCL view pairs of one training shape."""

from partsym.pipeline import log_to_file, view_job

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
view_job(
    snakemake.input.cloud,
    snakemake.output.store,
    method=params.method,
    sizes=params.sizes,
    counts=params.counts,
    n_fps=params.n_fps,
    seed=params.seed,
    offset=params.offset,
    anisotropic=params.anisotropic,
    reflection=params.reflection,
    n_jobs=snakemake.threads,
    key=params.key,
)
