# The tiny workflow overlay of the tests (docs/cluster.md): 2 chairs and 2 tables
# (one train, one test each), 2048 points and 32 centres per shape, two patch sizes,
# a 6 x 6 ICP matrix per training shape. Seconds per stage on 2 cores.
# Read by the `tiny_config` fixture (tests/conftest.py) and by tests/slurm/run_slurm_test.sh.
run: tiny
dataset: {kind: synthetic, categories: [Chair, Table], per_category: 2, seed: 3}
sample: {points: 2048, centres: 32}
patches: {sizes: [128, 256], points_per_patch: 64}
views: {counts: [4, 2]}
icp: {patches: 6, size: 256}
