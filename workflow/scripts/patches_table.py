"""Snakemake shim: per-shape status of the patches and views stages for one category."""

from partsym.datasets.index import read_index
from partsym.io.store import atomic_path
from partsym.workflow.logs import log_to_file
from partsym.workflow.status import patch_status_table

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
patches = dict(snakemake.params.patches)
views = dict(snakemake.params.views)
table = patch_status_table(patches, views, read_index(snakemake.input.index))
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False)
