# The release training recipe. Alone, it trains the VN-DGCNN encoders shipped as
# pretrained-symcl-vn and pretrained-symml-vn; with config/descriptor_mlp.yaml on top,
# the descriptor-mlp heads shipped as pretrained-symcl and pretrained-symml (the
# better ones on the real-mesh set, docs/training.md):
#   make release      (= snakemake --cores 2 --rerun-incomplete --configfile
#                      config/release.yaml config/descriptor_mlp.yaml -- train_symcl train_symml)
#   .venv/bin/python scripts/ship_weights.py --configfile config/release.yaml config/descriptor_mlp.yaml
#   make release-vn   (= snakemake --cores 2 --rerun-incomplete --configfile config/release.yaml
#                      --set-threads train_symcl=1 train_symml=1 -- train_symcl train_symml:
#                      about two hours of training on 2 CPU cores plus ~45 min of data
#                      stages, SymCL and SymML side by side, one core each)
#   .venv/bin/python scripts/ship_weights.py --suffix=-vn --configfile config/release.yaml
# Rerun either after an interruption and it continues from the newest checkpoints.
# docs/training.md has the reasons for each choice and the measured results.
run: release

dataset:
  # Furniture and the curved, CAD-like Mechanical family (gears, fans, wheels,
  # flanges): patches closer to those of real meshes. Only train and val are built.
  categories: [Chair, Table, StorageFurniture, Bed, Lamp, Mechanical]
  splits: [train, val]
  per_category: 12
  seed: 1

views:
  # Twice the default pairs per shape: more distinct pairs, fewer repeats per epoch.
  counts: [64, 32, 16]
  # The SymCL study (docs/training.md): per-axis U(0.8, 1.2) scaling teaches the
  # encoder to ignore stretches that d_ICP does not ignore; without it the final
  # pooled AUROC on the real set rose 0.741 -> 0.777.
  anisotropic: false

train:
  # A checkpoint per epoch; an epoch is ~6-25 min on one core, so an interrupted run
  # loses little. ~0.25 s of CPU per view pair (docs/encoder.md): SymCL 4 epochs of
  # all ~5600 pairs and SymML 16 epochs of ~200 batches are ~100 min each.
  checkpoint_every: 1
  symcl:
    epochs: 4
    batch_size: 32
    pairs_per_epoch: null
    # A softer temperature (the study: 0.741 -> 0.780) and half the default peak rate
    # (every study curve dipped while the rate was at its peak of 0.002).
    temperature: 0.2
    lr: 0.001
    warmup_epochs: 0.5
  symml:
    # Trained as its own model, as in the paper (and so it can run beside SymCL, one
    # core each).
    init: scratch
    epochs: 16
    batch_patches: 16
    batches_per_shape: 4
    lr: 0.001
    warmup_epochs: 1
