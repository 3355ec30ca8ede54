# SymCL and SymML (the VN-DGCNN) trained on the furniture train split mixed with the
# synthetic bench run's train split (config/bench.yaml: 112 chairs and 41 shapes of
# every other category, about 70 % of them train), stacked on config/furniture.yaml
# and scored on the same furniture test split. The synthetic shapes' view pairs and
# ICP matrices are read from the bench run's cache, so that run's data stages come
# first (make bench runs them in that order):
#   snakemake --cores 2 --configfile config/bench.yaml -- train_symcl train_symml
#   snakemake --cores 2 --rerun-incomplete --configfile config/furniture.yaml config/furniture_mixed.yaml -- results/furniture_mixed/report.md
run: furniture_mixed

train:
  mix: config/bench.yaml

bench:
  models: [symcl, symml, untrained, descriptor]
