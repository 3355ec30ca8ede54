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
# Patches per encoder call bound memory, not the embeddings: from the config, not a
# rule param, so that changing it reruns nothing.
options = dict(model=snakemake.params.model, batch_size=snakemake.config["detect"]["batch_size"])
tasks = [
    BatchTask(s.sid, s.out, partial(embed_job, s.cloud, s.patches, s.out, **options))
    for s in snakemake.params.shapes
]
run_batch(snakemake.output.manifest, tasks)
