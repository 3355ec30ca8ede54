# Paper Tables 2-3, "- offset center": SymCL views keep the patch centre.
# Use: snakemake --configfile config/ablations/no_offset.yaml ... (results/no_offset/)
run: no_offset

views:
  offset: false
