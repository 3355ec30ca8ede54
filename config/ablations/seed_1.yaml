# Not an ablation: the base run's encoders retrained from another seed (train.seed 1;
# the same data, patches and views). How far a model's rows move by training noise
# alone, the spread against which the ablations' differences are read
# (docs/benchmark.md, "Ablations").
# Use: snakemake --configfile config/ablations/seed_1.yaml ... (results/seed_1/)
run: seed_1

train:
  seed: 1
