# Not a paper ablation: verification splits a hypothesis with a pair of regions above
# delta_sim into groups whose pairs are all within it, instead of rejecting it whole
# as the paper does (docs/detect.md). Reuses everything up to the clusters.
# Use: snakemake --configfile config/ablations/split.yaml ... (results/split/)
run: split

detect:
  split_rejected: true
