# Paper Tables 2-3, "- multiple sizes": patches of one size only (δ_n = 1024).
# Use: snakemake --configfile config/ablations/single_size.yaml ... (results/single_size/)
# icp.size (1024) must stay among patches.sizes. views.counts has one entry per
# size: 56 = 32 + 16 + 8, the default's total, so that the ablation removes the
# variety of sizes, not training pairs. Stacked on config/paper.yaml, set
# views.counts to that overlay's total (248) instead.
run: single_size

patches:
  sizes: [1024]

views:
  counts: [56]
