# The furniture benchmark of the models that need no training, stacked on
# config/furniture.yaml: the descriptor (partsym detect's default), the shipped
# descriptor heads, an untrained VN-DGCNN and the ICP oracle, on the same test split
# (no view pairs, patch ICP matrices or training; the full run reuses all of it):
#   snakemake --cores 2 --rerun-incomplete --configfile config/furniture.yaml config/furniture_quick.yaml -- results/furniture_quick/psb_chair.csv
run: furniture_quick

bench:
  models: [descriptor, pretrained-symcl, pretrained-symml, untrained, oracle]
