# The furniture benchmark: artist-made models of Debian's sweethome3d-furniture
# (libraries BlendSwap-CC-0, BlendSwap-CC-BY and Scopia; partsym.datasets.furniture,
# docs/furniture.md), built into the cache, with a fixed seeded split (a third test).
#   bash scripts/system-deps.sh --furniture     (once, as root: the Debian package)
#   snakemake --cores 2 --rerun-incomplete --configfile config/furniture.yaml -- results/furniture/report.md
# Resumable: rerun the same command after an interruption.
run: furniture

dataset:
  kind: furniture

annotate:
  # Real models have more parts than the embedded furniture: 64 leaves out one
  # model (a chandelier of 66 parts).
  max_parts: 64
  # Left out: chosen per category at the gap of the part-pair d_ICP of the train+val
  # models (partsym.annotate.groups.gap_threshold; scripts/furniture_gap.py draws it).

bench:
  report_categories: [Chair, Table, StorageFurniture, Bed, Lamp]
  # Every model, on the same test split: the encoders this config trains on the
  # furniture train split (symcl, symml) and their untrained start, the descriptor,
  # the ICP oracle (on bench.oracle_shapes test models per category), and the
  # shipped weights (descriptor heads and VN-DGCNN).
  models:
    - symcl
    - symml
    - untrained
    - descriptor
    - oracle
    - pretrained-symcl
    - pretrained-symml
    - pretrained-symcl-vn
    - pretrained-symml-vn
