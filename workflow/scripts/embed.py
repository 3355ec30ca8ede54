"""Snakemake shim for the embed stage: every patch of each shape of a batch to a (C*S, d) .npy."""

import os

# Before torch starts OpenMP: spinning waits stall a 2-thread job on a shared CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from functools import partial  # noqa: E402

from partsym.workflow.batches import BatchTask, run_batch  # noqa: E402
from partsym.workflow.detect_jobs import embed_job  # noqa: E402
from partsym.workflow.logs import log_to_file  # noqa: E402

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
tasks = [
    BatchTask(sid, out, partial(embed_job, cloud, patches, out, model=params.model,
                                batch_size=params.batch_size))
    for sid, cloud, patches, out in params.shapes
]  # fmt: skip
run_batch(snakemake.output.manifest, tasks)
