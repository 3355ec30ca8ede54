"""Why SymCL does not learn: training variants side by side, learning curves on real meshes.

Builds SymCL training views for a few synthetic training shapes (dataset seed 0,
the default run's) once per augmentation setting, trains the fast encoder with
each variant for the same number of steps, and logs after every epoch the
retrieval metrics (mean per-mesh AUROC at δ_sim and Spearman, the training
log's validation) on the real-mesh set's
retrieval shapes (``results/cache/real/retrieval``, built by
``benchmarks/bench_retrieval.py --real``), and for the final model the pooled
AUROC and mAP. Prints one learning curve per variant and writes them to ``--csv``.

Variants (``--variants``, default all):

* ``default``: the shipped recipe (views U(0.8, 1.2) per-axis scale, centre
  offset among the 10 % nearest, τ = 0.1, batches mixed over shapes);
* ``mild-scale``: per-axis scale U(0.95, 1.05) instead;
* ``no-scale``: no anisotropic scale;
* ``tau-0.2`` / ``tau-0.05``: temperature;
* ``lr-low``: learning rate / 4.

    .venv/bin/python benchmarks/symcl_study.py --shapes 8 --epochs 6 --csv results/symcl_study.csv
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from partsym.constants import config_defaults
from partsym.datasets.synthetic import generate_shape, plan, write_shape
from partsym.geometry.cloud import sample_shape
from partsym.io import load_any
from partsym.nn.encoder import embed
from partsym.nn.weights import load_encoder
from partsym.train.data import IcpShape
from partsym.train.loop import train_symcl
from partsym.train.metrics import pooled_retrieval_metrics
from partsym.train.views import training_views

REPO = Path(__file__).resolve().parents[1]

#: name -> (view options, symcl overrides)
VARIANTS = {
    "default": ({}, {}),
    "mild-scale": ({"scale_range": (0.95, 1.05)}, {}),
    "no-scale": ({"anisotropic": False}, {}),
    "tau-0.2": ({}, {"temperature": 0.2}),
    "tau-0.05": ({}, {"temperature": 0.05}),
    "lr-low": ({}, {"lr": 0.0005}),
}


def real_validation(cache: Path, limit: int | None) -> list[IcpShape]:
    files = sorted((cache / "retrieval").glob("*.npz"))[:limit]
    shapes = []
    for file in files:
        with np.load(file) as data:
            shapes.append(IcpShape(file.stem, data["patches"], data["matrix"]))
    return shapes


def build_views(specs, view_options: dict, seed: int) -> dict:
    views = {}
    with tempfile.TemporaryDirectory() as root:
        for spec in specs:
            cloud = sample_shape(load_any(write_shape(generate_shape(spec), root)), 16384, 256,
                                 seed=seed)  # fmt: skip
            views[spec.anno_id] = training_views(
                cloud.points, cloud.centres, (512, 1024, 2048), (32, 16, 8), seed=seed,
                n_jobs=2, **view_options,
            )  # fmt: skip
    return views


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS))
    parser.add_argument("--shapes", type=int, default=8, help="training shapes")
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--val-shapes", type=int, default=None, help="real meshes (default all)")
    parser.add_argument("--cache", default=str(REPO / "results/cache/real"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--csv", default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    validation = real_validation(Path(args.cache), args.val_shapes)
    if not validation:
        raise SystemExit("symcl_study: no real retrieval shapes; run bench_retrieval.py --real")
    categories = ["Chair", "Table", "StorageFurniture", "Bed", "Lamp"]
    specs = [s for s in plan(categories, per_category=6, seed=0) if s.split == "train"]
    specs = specs[: args.shapes]
    base = config_defaults()["train"]
    base["symcl"] = dict(base["symcl"], epochs=args.epochs, pairs_per_epoch=None)
    rows = []
    built: dict[str, dict] = {}
    for name in args.variants:
        view_options, overrides = VARIANTS[name]
        key = repr(sorted(view_options.items()))
        if key not in built:
            started = time.perf_counter()
            built[key] = build_views(specs, view_options, seed=0)
            print(f"views {view_options or 'default'}: {time.perf_counter() - started:.0f} s")
        params = copy.deepcopy(base)
        params["symcl"].update(overrides)
        with tempfile.TemporaryDirectory() as out:
            started = time.perf_counter()
            train_symcl(built[key], out, params=params, validation=validation, progress=False,
                        threads=args.threads)  # fmt: skip
            log = pd.read_parquet(Path(out) / "train_log.parquet")
            model = load_encoder(Path(out) / "encoder.pt")
        seconds = time.perf_counter() - started
        final = pooled_retrieval_metrics([(embed(v.patches, model), v.matrix) for v in validation])
        per_epoch = log.groupby("epoch").last()
        for epoch, row in per_epoch.iterrows():
            rows.append({"variant": name, "epoch": int(epoch) + 1, "step": int(row["step"]) + 1,
                         "loss": float(log[log["epoch"] == epoch]["loss"].mean()),
                         "val_auroc": row["val_auroc"], "val_spearman": row["val_spearman"]})  # fmt: skip
        rows[-1].update({f"pooled_{k}": final[k] for k in ("auroc", "spearman", "map")})
        curve = " ".join(f"{r['val_auroc']:.3f}" for r in rows if r["variant"] == name)
        print(f"{name:<12} {seconds:>5.0f} s  mean per-mesh AUROC per epoch: {curve}; final "
              f"pooled AUROC {final['auroc']:.3f}, mAP {final['map']:.3f}", flush=True)
    if args.csv:
        pd.DataFrame(rows).to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
