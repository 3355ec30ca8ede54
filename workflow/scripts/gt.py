"""Snakemake shim: ground-truth part groups of one shape at its category's delta_sym."""

from partsym.pipeline import gt_job, log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
gt_job(
    snakemake.input.parts,
    snakemake.input.delta[0],
    snakemake.output.record,
    sid=snakemake.wildcards.sid,
    category=snakemake.params.category,
)
