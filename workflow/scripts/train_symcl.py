"""Snakemake shim for the train stage: SymCL on the view pairs of every training shape."""

import os

# Before torch starts OpenMP: spinning waits stall a 2-thread job on a shared CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from partsym.io.artefacts import (
    load_icp_shapes,  # noqa: E402
    read_view_stores,  # noqa: E402
)
from partsym.train.loop import train_symcl  # noqa: E402
from partsym.workflow.logs import log_to_file  # noqa: E402

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
validation = load_icp_shapes([(s.cloud, s.patches, s.icp) for s in params.validation])
train_symcl(
    read_view_stores(params.views),
    os.path.dirname(snakemake.output.encoder),
    params=params.train,
    validation=validation,
    threads=snakemake.threads,
)
