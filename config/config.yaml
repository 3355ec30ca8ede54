# The default run: the embedded synthetic dataset at CPU size.
#
# Every key, its default and its meaning are in the config schema,
# src/partsym/config.schema.yaml (workflow/schemas/config.schema.yaml links to it):
# the one place of the defaults, which the Snakefile fills in on load. The default
# run is the schema's defaults; print them, merged with any overlays, with
#   .venv/bin/python -m partsym.config [config/paper.yaml ...]
# This file holds only what the default run chooses on top of them (nothing yet),
# so set a key here to change the default run.
#
# Overlays (config/paper.yaml, config/ablations/*.yaml, your own) override any key:
#   snakemake --cores 2 --configfile config/ablations/split.yaml -- results/split/psb_chair.csv
# `run` names the results folder of an overlay (results/<run>/).
run: default
