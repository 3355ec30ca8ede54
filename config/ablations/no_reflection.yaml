# Paper Tables 2-3, "- reflections": SymCL views are never mirrored.
# Use: snakemake --configfile config/ablations/no_reflection.yaml ... (results/no_reflection/)
run: no_reflection

views:
  reflection: false
