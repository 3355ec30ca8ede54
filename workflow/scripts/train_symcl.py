"""Snakemake shim for the train stage: SymCL on the view pairs of every training shape."""

import os

# Before torch starts OpenMP: spinning waits stall a 2-thread job on a shared CPU.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from partsym.pipeline import log_to_file  # noqa: E402
from partsym.train import load_icp_shapes, train_symcl  # noqa: E402

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
inputs = snakemake.input
validation = load_icp_shapes(
    zip(inputs.val_clouds, inputs.val_patches, inputs.val_icp, strict=True)
)
train_symcl(
    list(inputs.views),
    os.path.dirname(snakemake.output.encoder),
    params=snakemake.params.train,
    validation=validation,
    threads=snakemake.threads,
)
