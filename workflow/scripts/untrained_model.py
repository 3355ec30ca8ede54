"""Snakemake shim for the train stage: the seeded, untrained encoder (a baseline)."""

from partsym.train.loop import save_untrained_encoder
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
save_untrained_encoder(snakemake.params.train, snakemake.output.encoder)
