# The descriptor heads trained on the furniture train split mixed with the synthetic
# bench run's (config/bench.yaml), stacked on config/furniture.yaml and
# config/furniture_heads.yaml (as config/furniture_mixed.yaml is for the VN-DGCNN):
#   snakemake --cores 2 --rerun-incomplete --configfile config/furniture.yaml config/furniture_heads.yaml config/furniture_heads_mixed.yaml -- results/furniture_heads_mixed/report.md
run: furniture_heads_mixed

train:
  mix: config/bench.yaml
