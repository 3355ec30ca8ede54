"""Snakemake shim for the dataset stage: generate or index the dataset."""

from partsym.workflow.data_jobs import build_dataset
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
build_dataset(snakemake.params.dataset, snakemake.params.root, snakemake.output.index)
