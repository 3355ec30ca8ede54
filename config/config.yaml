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

batching:
  # The per-shape stages run one Snakemake job per batch of up to this many shapes
  # of one category and split (each shape keeps its own cached artefact); fewer,
  # longer jobs keep the DAG of a large dataset small (docs/cluster.md).
  shapes_per_job: 50
  # Detection (embed, cluster, verify, grow) batches test shapes on its own: at paper
  # scale a CPU embeds one shape in ~20 min.
  detect_shapes_per_job: 10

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

annotate:
  # SymPartNet protocol (DESIGN §5): part x part d_ICP on every shape, ground-truth
  # groups = connected components of d_ICP <= delta_sym on test shapes.
  points_per_part: 1024
  max_parts: 30
  seed: 0
  # delta_sym per category; a category left out (or null) is calibrated on the
  # train+val shapes against the generator's gt_groups.json (synthetic only).
  # Real PartNet has no constructed groups: give a number per category.
  delta_sym: {}
  calibration_grid: {start: 0.0005, stop: 0.05, num: 25}

train:
  # One encoder per method, trained on the train split of every configured category;
  # validated on the val split's ICP matrices. device: auto = CUDA when present.
  # Sized for ~8 min on 2 CPU cores (docs/training.md); config/paper.yaml has the
  # paper's schedule.
  device: auto
  seed: 0
  encoder: fast
  checkpoint_every: 1
  symcl:
    epochs: 2
    batch_size: 32
    lr: 0.002
    weight_decay: 0.0001
    temperature: 0.1
    # a random 640 of the ~1120 pairs per epoch (null = all): keeps the default run
    # within ~8 min on 2 cores
    pairs_per_epoch: 640
    # fraction allowed: warm-up steps = round(warmup_epochs * steps per epoch)
    warmup_epochs: 0.25
  symml:
    init: symcl
    epochs: 3
    batch_patches: 16
    batches_per_shape: 2
    shapes_per_epoch: null  # null = every training shape once per epoch
    lr: 0.001
    weight_decay: 0.0001
    warmup_epochs: 0.25

detect:
  batch_size: 256
  hdbscan:
    min_cluster_size: 4
    min_samples: 2
    cluster_selection_epsilon: 0.0
  # Patch centres closer than this many times the median nearest-centre geodesic
  # spacing are neighbours when splitting a cluster into regions.
  neighbourhood: 1.5
  # Refinement adds points within refine_epsilon * h * sqrt(s / 512) of a region's
  # points (h: median point spacing; s: the patch size, whose stored 512-point FPS
  # sample is about that sparse), filling the sample back in (docs/detect.md).
  refine_epsilon: 2.0
  delta_sim: 0.005
  max_regions: 30
  # true: a hypothesis rejected for its distances is split into the groups of its
  # regions whose pairs are all within delta_sim (ours, docs/detect.md: more shapes
  # and true groups found, lower IoU, ~2.2x the verify+grow time); false: the
  # paper's rule, reject it whole.
  split_rejected: false
  # With split_rejected: a split group is left out when a kept symmetry with at least
  # as many regions matches each of its regions at this point-set IoU.
  split_cover_iou: 0.5
  grow: true
  grow_steps: 100
  grow_delta: 0.01
  # seed of the ICP restarts (verification and growing)
  seed: 0

bench:
  # Models in the benchmark tables (see docs/benchmark.md).
  models: [symcl, symml, untrained, descriptor, oracle]
  part_points: 512
  iou_points: 4096
  # PSB with the ICP oracle is O(patches^2) ICP runs: on this many test shapes per
  # category, with this many patches per shape.
  oracle_shapes: 2
  oracle_patches: 32
  # delta_sym per model for PSPSB, chosen on the train+val shapes only (never test):
  # candidates are this many quantiles of the calibration shapes' part distances
  # plus the paper's Table 4 values; criterion iou (the paper's: best IoU), iou_cov
  # (harmonic mean of IoU and COV) or pair_f1 (pooled F1 of part pairs); only
  # thresholds predicting on >= min_models_fraction of the sweep's largest #Models
  # are eligible (docs/benchmark.md).
  sweep_points: 40
  sweep_criterion: iou
  min_models_fraction: 0.9
  # Fixed delta_sym per model instead of the sweep, e.g. the paper's
  # {symcl: 0.025, symml: 0.00025}; a model left out is swept.
  thresholds: {}
  # Test shapes per category rendered in the report (GT vs SymCL vs SymML).
  render_shapes: 3
  # Categories in results/report.md (other categories' tables are one target away:
  # results/psb_table.csv, ...).
  report_categories: [Chair]
