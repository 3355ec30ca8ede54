"""Learning curves on the real-mesh set: every epoch checkpoint of a training run, scored.

The training log validates on the synthetic val shapes; this scores the same
checkpoints on the real-mesh set (pooled AUROC, Spearman and mAP over the cached
patches and reference matrices of ``bench_retrieval.py --real``), so a curve shows
whether training transfers. A run keeps only its newest two checkpoints, so the
script can ``--watch`` a running training and score each checkpoint as it appears:

    .venv/bin/python benchmarks/real_curve.py --watch \\
        results/cache/models/symcl/<key> results/cache/models/symml/<key>

Rows (``run, method, epoch, step, auroc, spearman, map``) are appended to ``--csv``
(default ``results/real_curve.csv``); a checkpoint already there is not scored
again. Without ``--watch`` it scores what is there and stops; with it, it polls
until every run has its ``encoder.pt``. Epoch 0 is the untrained encoder of the
run's seed (``--seed``, ``--encoder``: the runs' ``train`` settings).
"""

from __future__ import annotations

import argparse
import io
import os
import time
from pathlib import Path

# Before torch starts OpenMP: spinning waits would steal the training's cores.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import torch  # noqa: E402

from partsym.nn.encoder import embed  # noqa: E402
from partsym.train.checkpoints import CHECKPOINT_DIR, CHECKPOINT_MAGIC  # noqa: E402
from partsym.train.loop import ENCODERS, untrained_encoder  # noqa: E402
from partsym.train.metrics import pooled_retrieval_metrics  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
COLUMNS = ["run", "method", "epoch", "step", "auroc", "spearman", "map"]


def real_shapes(cache: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    files = sorted((cache / "retrieval").glob("*.npz"))
    if not files:
        raise SystemExit(f"{cache}/retrieval: no reference matrices; run bench_retrieval.py --real")
    shapes = []
    for file in files:
        with np.load(file) as data:
            shapes.append((data["patches"], data["matrix"]))
    return shapes


def read_checkpoint_body(path: Path) -> dict:
    data = path.read_bytes()
    if not data.startswith(CHECKPOINT_MAGIC):
        raise ValueError(f"{path}: not a partsym training checkpoint")
    return torch.load(io.BytesIO(data[len(CHECKPOINT_MAGIC) + 65 :]), weights_only=True)


def score(model, shapes) -> dict:
    scored = [(embed(patches, model), matrix) for patches, matrix in shapes]
    return pooled_retrieval_metrics(scored)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", type=Path, nargs="+", help="training output folders")
    parser.add_argument("--watch", action="store_true", help="poll until every run finished")
    parser.add_argument("--cache", type=Path, default=REPO / "results/cache/real")
    parser.add_argument("--csv", type=Path, default=REPO / "results/real_curve.csv")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--encoder", choices=ENCODERS, default="fast",
                        help="the runs' train.encoder")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="the runs' train.seed")
    parser.add_argument("--poll", type=float, default=60.0, help="seconds between polls")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    shapes = real_shapes(args.cache)
    params = {"encoder": args.encoder, "seed": args.seed}
    done = set()
    if args.csv.exists():
        old = pd.read_csv(args.csv)
        done = {(str(r), int(e)) for r, e in zip(old["run"], old["epoch"], strict=True)}
    while True:
        for run in args.runs:
            checkpoints = sorted((run / CHECKPOINT_DIR).glob("epoch-*.pt"))
            for path in [None, *checkpoints]:
                epoch = 0 if path is None else int(path.stem.split("-")[1])
                if (str(run), epoch) in done:
                    continue
                # The workflow's layout: results/cache/models/<method>/<key>.
                method = run.parent.name
                model = untrained_encoder(params)
                step = 0
                if path is not None:
                    try:
                        payload = read_checkpoint_body(path)
                    except (OSError, ValueError, RuntimeError) as error:
                        print(f"skipping {path}: {error}")  # being written or pruned
                        continue
                    model.load_state_dict(payload["model"])  # a wrong --encoder fails here
                    step = int(payload["log"]["step"][-1])
                metrics = score(model, shapes)
                row = {"run": str(run), "method": method, "epoch": epoch, "step": step,
                       **{k: metrics[k] for k in ("auroc", "spearman", "map")}}  # fmt: skip
                print(
                    f"{run.name} {method} epoch {epoch} step {step}: AUROC {row['auroc']:.3f} "
                    f"Spearman {row['spearman']:.3f} mAP {row['map']:.3f}",
                    flush=True,
                )
                frame = pd.DataFrame([row], columns=COLUMNS)
                frame.to_csv(args.csv, mode="a", header=not args.csv.exists(), index=False)
                done.add((str(run), epoch))
        if not args.watch or all((run / "encoder.pt").exists() for run in args.runs):
            break
        time.sleep(args.poll)


if __name__ == "__main__":
    main()
