# The paper's sizes (§3.1, §4): for a GPU machine or a cluster.
# Use: snakemake --workflow-profile profiles/slurm --configfile config/paper.yaml -- results/paper/psb_chair.csv
run: paper

sample:
  points: 65536
  centres: 2048

patches:
  sizes: [512, 1024, 2048, 4096, 8192]

views:
  counts: [128, 64, 32, 16, 8]

icp:
  patches: 64

train:
  # Paper §4: SymCL batch 16, 500 epochs of 10k view pairs; SymML 50 epochs of 10k
  # shapes, one batch of 16 patches per shape. The paper names no learning rate,
  # temperature or warm-up; these are ours.
  encoder: paper
  symcl:
    epochs: 500
    batch_size: 16
    pairs_per_epoch: 10000
    lr: 0.001
    temperature: 0.1
    warmup_epochs: 5
  symml:
    # The paper trains SymML as its own model (§3.3), not from SymCL's weights.
    init: scratch
    epochs: 50
    batch_patches: 16
    batches_per_shape: 1
    shapes_per_epoch: 10000
    lr: 0.0005
    warmup_epochs: 1

# HDBSCAN: detect.hdbscan.scale_with_patches (the default) scales min_cluster_size 4
# and min_samples 2 (chosen for 768 patches) by sqrt(10240 / 768) to 15 and 7 here,
# about the authors' 15-20 and 5 (partsym.detect.cluster.scaled_sizes).

bench:
  # The oracle's patch d_ICP matrix, as the ICP stage's (64 patches).
  oracle_patches: 64
  # PSPSB thresholds: swept on train+val, as in the default run; the paper's fixed
  # values are the overlay config/paper_thresholds.yaml.
