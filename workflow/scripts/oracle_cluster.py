"""Snakemake shim for the ICP oracle's cluster stage: HDBSCAN on a patch d_ICP matrix per shape."""

from functools import partial

from partsym.workflow.batches import BatchTask, run_batch
from partsym.workflow.detect_jobs import oracle_cluster_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
oracle = snakemake.params.oracle
options = dict(hdbscan=dict(oracle["hdbscan"]), n_patches=oracle["patches"],
               size=oracle["size"], icp=dict(oracle["icp"]), n_jobs=snakemake.threads)  # fmt: skip
tasks = [
    BatchTask(s.sid, s.out, partial(oracle_cluster_job, s.cloud, s.patches, s.out, **options))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
