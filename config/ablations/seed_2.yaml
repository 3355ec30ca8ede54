# Not an ablation: the base run's encoders retrained from a third seed (train.seed 2),
# beside seed_1: two retrainings give the spread of training noise alone against
# which the ablations' differences are read (docs/benchmark.md, "Ablations").
# Use: snakemake --configfile config/ablations/seed_2.yaml ... (results/seed_2/)
run: seed_2

train:
  seed: 2
