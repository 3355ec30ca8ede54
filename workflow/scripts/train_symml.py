"""Snakemake shim for the train stage: SymML on the ICP matrices of every training shape."""

import os

# Before torch starts OpenMP: spinning waits stall a 2-thread job on a shared CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from partsym.io.artefacts import load_icp_shapes  # noqa: E402
from partsym.train.loop import train_symml  # noqa: E402
from partsym.workflow.logs import log_to_file  # noqa: E402

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
params = snakemake.params
shapes, validation = (
    load_icp_shapes([(s.cloud, s.patches, s.icp) for s in group])
    for group in (params.shapes, params.validation)
)
train_symml(
    shapes,
    os.path.dirname(snakemake.output.encoder),
    params=params.train,
    init=snakemake.input.init[0] if snakemake.input.init else None,
    validation=validation,
    threads=snakemake.threads,
)
