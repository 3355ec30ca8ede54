"""Snakemake shim for the embed stage: every patch of one shape to a (C*S, d) .npy."""

import os

# Before torch starts OpenMP: spinning waits stall a 2-thread job on a shared CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from partsym.detect_jobs import embed_job  # noqa: E402
from partsym.pipeline import log_to_file  # noqa: E402

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
embed_job(
    snakemake.input.cloud,
    snakemake.input.patches,
    snakemake.output.embed,
    model=snakemake.params.model,
    batch_size=snakemake.params.batch_size,
)
