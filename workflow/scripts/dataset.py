"""Snakemake shim for the dataset stage: generate or index the dataset."""

from partsym.pipeline import build_dataset, log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
build_dataset(snakemake.params.dataset, snakemake.params.root, snakemake.output.index)
