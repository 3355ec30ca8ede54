"""Snakemake shim for the cluster stage: embeddings to HDBSCAN labels (Parquet) per shape of a batch."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.detect_jobs import cluster_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
hdbscan = dict(snakemake.params.hdbscan)
tasks = [
    BatchTask(s.sid, s.out, partial(cluster_job, s.embed, s.patches, s.out, hdbscan=hdbscan))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks, workers=snakemake.threads)
