"""Snakemake shim for the train stage: SymML on the ICP matrices of every training shape."""

import os

# Before torch starts OpenMP: spinning waits stall a 2-thread job on a shared CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from partsym.pipeline import log_to_file  # noqa: E402
from partsym.train import load_icp_shapes, train_symml  # noqa: E402

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
inputs = snakemake.input
shapes = load_icp_shapes(zip(inputs.clouds, inputs.patches, inputs.icp, strict=True))
validation = load_icp_shapes(
    zip(inputs.val_clouds, inputs.val_patches, inputs.val_icp, strict=True)
)
train_symml(
    shapes,
    os.path.dirname(snakemake.output.encoder),
    params=snakemake.params.train,
    init=inputs.init[0] if inputs.init else None,
    validation=validation,
    threads=snakemake.threads,
)
