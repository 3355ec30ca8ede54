# The paper's sizes (§3.1, §4): for a GPU machine or a cluster.
# Use: snakemake --configfile config/paper.yaml --profile profiles/slurm ...
run: paper

sample:
  points: 65536
  centres: 2048
