# The paper's sizes (§3.1, §4): for a GPU machine or a cluster.
# Use: snakemake --configfile config/paper.yaml --profile profiles/slurm ...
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
