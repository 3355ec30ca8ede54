# Paper Tables 2-3, "Euclidean": patches are the s Euclidean nearest points
# instead of the s geodesically nearest.
# Use: snakemake --configfile config/ablations/euclidean.yaml ... (results/euclidean/)
run: euclidean

patches:
  method: euclidean
