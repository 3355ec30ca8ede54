#!/usr/bin/env bash
# The GPU step of scripts/gpu_train.py, on a machine with PyTorch and CUDA but without
# the geometry stack (run from the repository root, gpu/ carried there):
#   bash scripts/gpu_train.sh [--minutes 9 | --symcl-epochs N --symml-epochs M]
# Installs the wheels `gpu_train.py pack` downloaded, then trains into $OUT
# (default gpu/out). docs/training.md, "Training on a GPU".
set -euo pipefail
python3 -m pip install --quiet --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/partsym-site gpu/wheels/*.whl
export PYTHONPATH="/tmp/partsym-site:src${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
python3 scripts/gpu_train.py train gpu/bundle.npz --out "${OUT:-gpu/out}" "$@"
