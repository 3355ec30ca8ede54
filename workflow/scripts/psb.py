"""Snakemake shim: a PSB table of one category (whole-shape detection, every model):
the verified hypotheses (``psb``, the paper's) or the grown regions (``psb_grown``)."""

from partsym.workflow.bench_jobs import psb_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
psb_job(
    snakemake.params.category,
    {model: list(shapes) for model, shapes in snakemake.params.detections.items()},
    grown=snakemake.params.grown,
    table=snakemake.output.table,
    per_shape=snakemake.output.per_shape,
)
