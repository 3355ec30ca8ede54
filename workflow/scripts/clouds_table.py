"""Snakemake shim: per-shape status of the sample stage for one category."""

from partsym.datasets.index import read_index
from partsym.io.store import atomic_path
from partsym.workflow.logs import log_to_file
from partsym.workflow.status import sample_status_table

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
clouds = dict(snakemake.params.clouds)
table = sample_status_table(clouds, read_index(snakemake.input.index))
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False)
