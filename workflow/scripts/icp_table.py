"""Snakemake shim: per-shape status and d_ICP statistics of the icp stage for one category."""

from partsym.datasets.index import read_index
from partsym.io.store import atomic_path
from partsym.workflow.logs import log_to_file
from partsym.workflow.status import icp_status_table

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
stores = dict(snakemake.params.stores)
table = icp_status_table(stores, read_index(snakemake.input.index))
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False)
