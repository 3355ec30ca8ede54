"""Snakemake shim for the train stage: the seeded, untrained encoder (a baseline)."""

from partsym.pipeline import log_to_file
from partsym.train import save_untrained_encoder

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
save_untrained_encoder(snakemake.params.train, snakemake.output.encoder)
