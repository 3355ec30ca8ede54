# Not a paper ablation: verification as in the paper, a hypothesis with any pair of
# regions above delta_sim is rejected whole instead of split (docs/detect.md).
# Use: snakemake --configfile config/ablations/no_split.yaml ... (results/no_split/)
run: no_split

detect:
  split_rejected: false
