# Default run: the embedded synthetic dataset at CPU size.
# Overlays (config/ablations/*.yaml, config/paper.yaml) override any key;
# `run` names the results folder of an overlay (results/<run>/).
run: default

dataset:
  # synthetic: the embedded generator; partnet: a PartNet root (set `root`).
  kind: synthetic
  root: null
  categories: [Chair, Table, StorageFurniture, Bed, Lamp]
  splits: [train, val, test]
  # Synthetic generator only:
  per_category: 6
  seed: 0

sample:
  points: 16384
  centres: 256
  seed: 0
