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

patches:
  # geodesic (heat method) or euclidean (the paper's ablation)
  method: geodesic
  sizes: [512, 1024, 2048]
  points_per_patch: 512

views:
  # SymCL training view pairs per size (same order as patches.sizes), train split only
  counts: [32, 16, 8]
  offset: true
  anisotropic: true
  reflection: true
  seed: 0

icp:
  # d_ICP matrix between the first `patches` FPS centres' patches of one size,
  # for every training shape (SymML supervision). Paper: 64 patches of 2^10.
  patches: 32
  size: 1024
  restarts: 30
  max_iter: 100
  method: fast
  seed: 0
  row_block: 4
