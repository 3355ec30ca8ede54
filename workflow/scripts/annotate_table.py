"""Snakemake shim: per-shape ground truth of one category and its agreement with the
constructed groups (pooled pairwise precision/recall per split, in the log)."""

import logging

from partsym.datasets.index import read_index
from partsym.io.store import atomic_path
from partsym.workflow.logs import log_to_file
from partsym.workflow.status import annotate_status_table

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
records = dict(snakemake.params.records)
table = annotate_status_table(records, read_index(snakemake.input.index))
scored = table[(table["status"] == "ok") & table["true_positive"].notna()]
for split, rows in scored.groupby("split"):
    tp, fp, fn = (rows[c].sum() for c in ("true_positive", "false_positive", "false_negative"))
    logging.getLogger("partsym").info(
        "%s: pairwise precision %.3f recall %.3f over %d shapes",
        split, tp / max(tp + fp, 1), tp / max(tp + fn, 1), len(rows),
    )  # fmt: skip
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False)
