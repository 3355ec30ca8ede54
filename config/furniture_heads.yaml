# The descriptor heads (train.encoder: descriptor-mlp, partsym.nn.descriptor_head)
# trained on the furniture train split, stacked on config/furniture.yaml, with the
# recipe of the shipped heads (config/descriptor_mlp.yaml: SymCL temperature 0.02,
# SymML from the SymCL head). Its tables hold these heads, their untrained start
# and the descriptor they learn on, on the same test split as the furniture run:
#   snakemake --cores 2 --rerun-incomplete --configfile config/furniture.yaml config/furniture_heads.yaml -- results/furniture_heads/report.md
# Reuses the furniture run's data stages, patches, views and ICP matrices.
run: furniture_heads

train:
  encoder: descriptor-mlp
  symcl:
    temperature: 0.02
  symml:
    init: symcl

bench:
  models: [symcl, symml, untrained, descriptor]
