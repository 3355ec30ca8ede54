# Paper Tables 2-3, "- scaling": no per-axis U(0.8, 1.2) scaling of SymCL views.
# Use: snakemake --configfile config/ablations/no_anisotropic.yaml ... (results/no_anisotropic/)
run: no_anisotropic

views:
  anisotropic: false
