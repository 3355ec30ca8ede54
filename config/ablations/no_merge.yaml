# Not a paper ablation but the paper's own rule: every verified hypothesis is its own
# symmetry (the paper scores PSB per verified cluster), where partsym's verify stage
# first merges hypotheses that share a copy or whose transforms compose (detect.merge,
# docs/detect.md). Changes PSB only (PSPSB reads the embeddings); reuses everything
# up to the clusters.
# Use: scripts/ablations.py --base config/furniture.yaml --only no_merge --category chair
run: no_merge

detect:
  merge: false
