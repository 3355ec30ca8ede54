"""Patch retrieval of every model on the same patches: held-out synthetic shapes or real meshes.

For each shape, the first 32 FPS-centred patches of size 1024 (the workflow's
default sampling, 16384 points) and a reference d_ICP matrix (both directions,
60 restarts, the smaller kept: :mod:`partsym.bench.retrieval`). For each model,
the latent cosine distances of the patches rank the pairs; printed per shape and
pooled over shapes: the AUROC for the pairs with d_ICP <= δ_sim against the
rest, the Spearman correlation with d_ICP, and the mean average precision of
every patch querying the others (:func:`partsym.train.pooled_retrieval_metrics`).

Models, all in one run: the shipped ``pretrained-symcl`` and ``pretrained-symml``
(learned metrics on the descriptor, ``descriptor-mlp``), the shipped VN-DGCNN
encoders ``pretrained-symcl-vn`` and ``pretrained-symml-vn`` (``--shipped``), the
main job's quickly trained SymCL and SymML (the
``results/cache/models/{symcl,symml}/<key>/encoder.pt`` of ``config/config.yaml``'s
cache keys, or ``--quick-symcl`` / ``--quick-symml``), the untrained VN-DGCNN, and
the hand-crafted descriptor (:mod:`partsym.geometry.descriptors`), which is also
the untrained descriptor-mlp head (its last layer starts at zero). A model whose
weights are absent is skipped with a message.

    .venv/bin/python benchmarks/bench_retrieval.py            # held-out synthetic shapes
    .venv/bin/python benchmarks/bench_retrieval.py --real     # the real-mesh set

``--real`` builds the real-mesh set (:mod:`partsym.datasets.real`: OpenSCAD's
examples, assimp's test models, meshes inside installed wheels) into
``--cache`` (default ``results/cache/real``) on first use, with its manifest;
patches and reference matrices are cached there too (``retrieval/<mesh>.npz``),
so a rerun only embeds. ``--csv`` writes every row. ``--halves`` also pools each
model over the shapes at even and at odd positions separately ("select" and
"report"): a setting chosen on one half is then scored on shapes that did not
choose it. ``--shipped`` takes encoder files as well as shipped names.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import torch

from partsym.bench.retrieval import REFERENCE_RESTARTS, load_or_build, retrieval_rows
from partsym.config import load_config
from partsym.datasets.real import build_real_meshes
from partsym.datasets.synthetic import generate_shape, plan, write_shape
from partsym.errors import InputError
from partsym.geometry.descriptors import describe
from partsym.nn.encoder import embed
from partsym.nn.weights import load_encoder
from partsym.train.loop import untrained_encoder
from partsym.workflow.keys import cache_keys

REPO = Path(__file__).resolve().parents[1]


#: Shipped weights scored beside the default names: the VN-DGCNN encoders.
EXTRA_SHIPPED = ("pretrained-symcl-vn", "pretrained-symml-vn")


def main_job_model(method: str) -> str | None:
    """The main job's encoder of a method (``config/config.yaml``'s cache key), if trained.

    Not merely the newest file under ``results/cache/models``: other configs (the
    release recipe, a study's variants) train there too.
    """
    config = load_config(REPO / "config" / "config.yaml").to_dict()
    path = REPO / "results/cache/models" / method / cache_keys(config)[method] / "encoder.pt"
    return str(path) if path.is_file() else None


def build_options(args) -> dict:
    return {"points": args.points, "centres": args.centres, "patches": args.patches,
            "size": args.size, "restarts": args.restarts, "seed": 0, "n_jobs": args.threads}  # fmt: skip


def real_shapes(args) -> list:
    cache = Path(args.cache or REPO / "results/cache/real")
    manifest = build_real_meshes(cache)
    print(f"real-mesh set in {cache}: {len(manifest.meshes)} meshes kept, "
          f"{len(manifest.rejected)} candidates rejected (manifest.json says why)")  # fmt: skip
    if not manifest.meshes:
        sys.exit("bench_retrieval: no real mesh found; install Debian openscad and "
                 "assimp-testmodels (scripts/system-deps.sh --real)")  # fmt: skip
    entries = manifest.meshes[: args.max_shapes] if args.max_shapes else manifest.meshes
    shapes = []
    for entry in entries:
        started = time.perf_counter()
        try:
            shape = load_or_build(cache / "retrieval" / f"{entry['name']}.npz",
                                  cache / entry["file"], name=entry["name"], **build_options(args))  # fmt: skip
        except InputError as error:
            print(f"  {entry['name']}: skipped ({error.problem})")
            continue
        print(f"  {entry['name']}: {shape.positives} symmetric pairs of "
              f"{len(shape.matrix) * (len(shape.matrix) - 1) // 2} "
              f"({time.perf_counter() - started:.0f} s)", flush=True)  # fmt: skip
        shapes.append(shape)
    return shapes


def synthetic_shapes(args) -> list:
    cache = Path(args.cache) if args.cache else None
    specs = plan(args.categories, per_category=args.per_category, seed=args.seed)
    shapes = []
    with tempfile.TemporaryDirectory() as root:
        for spec in specs:
            folder = write_shape(generate_shape(spec), root)
            name = f"{spec.anno_id}-{args.seed}"
            if cache is None:
                stored = Path(root) / f"{name}.npz"
            else:
                stored = cache / "retrieval" / f"{name}.npz"
            shape = load_or_build(stored, folder, name=f"{spec.category}/{spec.anno_id}",
                                  **build_options(args))  # fmt: skip
            print(f"  {shape.name}: {shape.positives} symmetric pairs", flush=True)
            shapes.append(shape)
    return shapes


def models(args) -> dict:
    found = {}
    sources = [("pretrained-symcl", args.symcl), ("pretrained-symml", args.symml),
               ("quick-symcl", args.quick_symcl or main_job_model("symcl")),
               ("quick-symml", args.quick_symml or main_job_model("symml"))]  # fmt: skip
    sources += [(name, name) for name in args.shipped]
    for name, source in sources:
        if source is None:
            print(f"{name}: skipped (no trained model; run `make run` first)")
            continue
        try:
            model = load_encoder(source)
        except InputError as error:
            print(f"{name}: skipped ({error})")
            continue
        found[name] = lambda patches, model=model: embed(patches, model)
    untrained = untrained_encoder({"seed": 0, "encoder": "fast"})
    found["untrained"] = lambda patches: embed(patches, untrained)
    found["descriptor"] = describe
    return found


def print_table(rows: list[dict]) -> None:
    table = pd.DataFrame(rows)
    pooled = table[table["shape"] == "pooled"].set_index("model")
    print(f"\npooled over {table['shape'].nunique() - 1} shapes "
          f"({int(pooled['pairs'].iloc[0])} pairs, {int(pooled['positives'].iloc[0])} "
          f"with d_ICP <= delta_sim)")  # fmt: skip
    per_shape = table[table["shape"] != "pooled"].pivot(index="shape", columns="model",
                                                         values="auroc")  # fmt: skip
    per_shape = per_shape[list(pooled.index)]
    defined = per_shape.dropna()
    name_width = max(18, *(len(str(m)) for m in pooled.index))
    print(f"{'model':<{name_width}} {'auroc':>7} {'spearman':>9} {'mAP':>7}   "
          f"shapes whose AUROC beats the descriptor's (of {len(defined)})")  # fmt: skip
    for model, row in pooled.iterrows():
        beats = int((defined[model] > defined["descriptor"]).sum())
        print(f"{model:<{name_width}} {row['auroc']:>7.3f} {row['spearman']:>9.3f} {row['map']:>7.3f}   "
              f"{beats:>3}")  # fmt: skip
    print("\nAUROC per shape (blank: no symmetric pair)")
    width = max(len(str(s)) for s in per_shape.index)
    print(" " * width + "".join(f" {m[:10]:>10}" for m in per_shape.columns))
    for shape, values in per_shape.iterrows():
        cells = "".join(f" {'':>10}" if math.isnan(v) else f" {v:>10.3f}" for v in values)
        print(f"{shape:<{width}}{cells}")


def print_halves(found: dict, shapes: list) -> None:
    """Pooled AUROC / Spearman / mAP over the even-position ("select") and
    odd-position ("report") shapes, one line per model."""
    pooled = {}
    for half, subset in (("select", shapes[0::2]), ("report", shapes[1::2])):
        table = pd.DataFrame(retrieval_rows(found, subset))
        pooled[half] = table[table["shape"] == "pooled"].set_index("model")
    width = max(18, *(len(str(m)) for m in found))
    print(f"\nhalves: select = {len(shapes[0::2])} shapes at even positions, "
          f"report = {len(shapes[1::2])} at odd ones; AUROC / Spearman / mAP")  # fmt: skip
    for model in found:
        cells = "".join(
            f"   {half} {pooled[half].loc[model, 'auroc']:.3f} / "
            f"{pooled[half].loc[model, 'spearman']:.3f} / {pooled[half].loc[model, 'map']:.3f}"
            for half in pooled
        )
        print(f"{model:<{width}}{cells}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--real", action="store_true", help="the real-mesh set, not synthetic")
    parser.add_argument("--symcl", default="pretrained-symcl", help="encoder file or shipped name")
    parser.add_argument("--symml", default="pretrained-symml", help="encoder file or shipped name")
    parser.add_argument("--quick-symcl", default=None, help="default: the main job's SymCL")
    parser.add_argument("--quick-symml", default=None, help="default: the main job's SymML")
    parser.add_argument("--shipped", nargs="*", default=list(EXTRA_SHIPPED),
                        help="more shipped weights to score, by name")  # fmt: skip
    parser.add_argument("--categories", nargs="+",
                        default=["Chair", "Table", "StorageFurniture", "Lamp"])  # fmt: skip
    parser.add_argument("--per-category", type=int, default=1)
    parser.add_argument("--seed", type=int, default=20261213, help="dataset seed (default run: 0)")
    parser.add_argument("--points", type=int, default=16384)
    parser.add_argument("--centres", type=int, default=256)
    parser.add_argument("--patches", type=int, default=32)
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--restarts", type=int, default=REFERENCE_RESTARTS)
    parser.add_argument("--max-shapes", type=int, default=None, help="first N real meshes only")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--cache", default=None,
                        help="folder of built shapes (--real default: results/cache/real)")  # fmt: skip
    parser.add_argument("--csv", default=None, help="write every row here")
    parser.add_argument("--halves", action="store_true",
                        help="also pool over the even-position and odd-position shapes")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    shapes = real_shapes(args) if args.real else synthetic_shapes(args)
    found = models(args)
    rows = retrieval_rows(found, shapes)
    print_table(rows)
    if args.halves:
        print_halves(found, shapes)
    if args.csv:
        pd.DataFrame(rows).to_csv(args.csv, index=False)
        print(f"\nwrote {args.csv}")


if __name__ == "__main__":
    main()
