"""Train SymCL and SymML with the paper's network on a GPU lent for a few minutes.

Two steps, because the GPU machine has PyTorch but not the geometry stack:

1. Here, after the workflow's data stages of a config have run (``make release-vn``
   builds those of config/release.yaml first), pack the training data into one
   bundle (views as float16, ~35 MB for the release config)::

       .venv/bin/python scripts/gpu_train.py pack --configfile config/release.yaml

   It writes ``gpu/bundle.npz`` (``gpu/`` is git-ignored and travels with
   ``carry``) and the wheels the import chain needs there (trimesh, potpourri3d)
   into ``gpu/wheels/`` (pip download; the registry is reachable from here).

2. There, time-boxed (docs/training.md, "Training on a GPU")::

       bash scripts/gpu_train.sh            # = pip install the wheels + the line below
       python3 scripts/gpu_train.py train gpu/bundle.npz --out $OUT --minutes 9

   It measures a few steps of each method, sizes the epochs of SymCL (55 % of the
   budget) and SymML (45 %) to fit ``--minutes`` (or takes ``--symcl-epochs`` and
   ``--symml-epochs``), trains both with the paper's encoder and the ``train``
   section of config/paper.yaml (``--train-config``), and writes
   ``symcl/encoder.pt``, ``symcl/train_log.parquet``, the same for ``symml/``,
   ``gpu_train.json`` (device, measured step times, chosen epochs, times, the
   bundle's config, keys and training parameters, the command) and ``gpu_train.log`` under ``--out``.
   The epochs it chose reproduce the run with ``--symcl-epochs/--symml-epochs``.

Ship the result with ``scripts/ship_weights.py --symcl .../symcl/encoder.pt --symml
.../symml/encoder.pt``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

# Before torch starts OpenMP: spinning waits stall a CPU run on a shared machine.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import torch  # noqa: E402

from partsym.errors import InputError  # noqa: E402
from partsym.train.bundle import read_bundle, write_bundle  # noqa: E402
from partsym.train.data import stack_views  # noqa: E402
from partsym.train.loop import (  # noqa: E402
    resolve_device,
    train_symcl,
    train_symml,
    untrained_encoder,
)
from partsym.train.losses import log_ratio_loss, nt_xent_loss  # noqa: E402

log = logging.getLogger("gpu_train")

#: Share of the time budget for SymCL; SymML gets the rest (their paper schedules
#: cost about the same: 5M view pairs against 500k batches of 16 patches).
SYMCL_SHARE = 0.55
#: Validation, checkpoints and the first epoch's warm-up on top of the measured steps.
OVERHEAD = 1.2
#: Packages the import chain of partsym.train needs that the GPU image lacks.
WHEELS = ("trimesh", "potpourri3d")


# ------------------------------------------------------------------------- pack
def pack(
    overlays: list[Path], train_overlays: list[Path], out: Path, view_dtype: str, wheels: bool
) -> None:
    from partsym.config import load_config
    from partsym.datasets.index import plan_dataset
    from partsym.io.artefacts import load_icp_shapes, read_view_stores
    from partsym.workflow.keys import cache_keys

    config = load_config(REPO / "config" / "config.yaml", *overlays).to_dict()
    keys = cache_keys(config)
    cache = REPO / "results" / "cache"
    shapes = plan_dataset(config["dataset"])

    def stage(name: str, sid: str, ext: str) -> Path:
        path = cache / name / keys[name] / f"{sid}{ext}"
        if not path.exists():
            raise SystemExit(f"{path}: missing; run the config's data stages first (make release-vn)")
        return path

    def icp_triples(split: str) -> list:
        return [
            (
                stage("sample", s.sid, ".npz"),
                stage("patches", s.sid, ".zarr"),
                stage("icp", s.sid, ".zarr"),
            )
            for s in shapes
            if s.split == split
        ]

    views = read_view_stores(stage("views", s.sid, ".zarr") for s in shapes if s.split == "train")
    train, validation = load_icp_shapes(icp_triples("train")), load_icp_shapes(icp_triples("val"))
    # The GPU image has no jsonschema: the training parameters are resolved here.
    train_params = load_config(REPO / "config" / "config.yaml", *train_overlays).to_dict()["train"]
    meta = {
        "config": config,
        "keys": keys,
        "overlays": [str(p) for p in overlays],
        "train_params": train_params,
        "train_overlays": [str(p) for p in train_overlays],
    }
    path = write_bundle(out / "bundle.npz", views, train, validation, meta, view_dtype=view_dtype)
    n_pairs = sum(len(v.views) for v in views.values())
    print(
        f"{path}: {n_pairs} view pairs of {len(views)} shapes, {len(train)} train and "
        f"{len(validation)} val ICP shapes, {path.stat().st_size / 2**20:.1f} MiB"
    )
    if wheels:
        target = out / "wheels"
        target.mkdir(parents=True, exist_ok=True)
        versions = []
        for name in WHEELS:
            from importlib.metadata import version

            versions.append(f"{name}=={version(name)}")
        command = [
            sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
            "--only-binary=:all:", "--python-version", "3.12", "--implementation", "cp",
            "--platform", "manylinux_2_28_x86_64", "--platform", "manylinux_2_17_x86_64",
            "--platform", "manylinux2014_x86_64", "-d", str(target), *versions,
        ]  # fmt: skip
        subprocess.run(command, check=True)
        print(f"{target}: " + " ".join(sorted(p.name for p in target.glob("*.whl"))))


# ------------------------------------------------------------------------ train
def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def probe_step_seconds(params: dict, bundle, device: torch.device, steps: int = 6) -> dict:
    """Seconds per optimizer step of SymCL and SymML on ``device`` (a throwaway model)."""
    stacked, _ = stack_views(bundle.views)
    cl, ml = params["symcl"], params["symml"]
    pairs = torch.from_numpy(stacked[: int(cl["batch_size"])]).to(device)
    rows = slice(0, int(ml["batch_patches"]))
    patches = torch.from_numpy(bundle.train[0].patches[rows]).to(device)
    target = torch.from_numpy(bundle.train[0].matrix[rows, rows]).to(device)

    def loss(method: str, model: torch.nn.Module) -> torch.Tensor:
        if method == "symml":
            return log_ratio_loss(model(patches), target)
        z = model(torch.cat([pairs[:, 0], pairs[:, 1]]))
        return nt_xent_loss(z[: len(pairs)], z[len(pairs) :], float(cl["temperature"]))

    result = {}
    for method in ("symcl", "symml"):
        model = untrained_encoder(params).to(device).train()
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
        timings = []
        for _ in range(steps):
            _sync(device)
            start = time.perf_counter()
            optimizer.zero_grad()
            loss(method, model).backward()
            optimizer.step()
            _sync(device)
            timings.append(time.perf_counter() - start)
        warm = sorted(timings[2:])  # the first steps pay for allocation and kernel loading
        result[method] = float(warm[len(warm) // 2])
    return result


def fitted_epochs(seconds: float, steps_per_epoch: int, step_seconds: float) -> int:
    """Whole epochs of ``steps_per_epoch`` steps that fit ``seconds`` (at least 1)."""
    return max(1, math.floor(seconds / (OVERHEAD * steps_per_epoch * step_seconds)))


def train(args: argparse.Namespace) -> None:
    started = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    logging.basicConfig(
        level=logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        handlers=[logging.FileHandler(args.out / "gpu_train.log"), logging.StreamHandler()],
    )
    bundle = read_bundle(args.bundle)
    params = bundle.meta["train_params"]
    params["encoder"] = args.encoder
    device = resolve_device(args.device)
    params["device"] = device.type
    n_pairs = sum(len(v.views) for v in bundle.views.values())
    cl, ml = params["symcl"], params["symml"]
    cl_pairs = min(int(cl.get("pairs_per_epoch") or n_pairs), n_pairs)
    cl_steps = cl_pairs // int(cl["batch_size"])
    ml_shapes = min(int(ml.get("shapes_per_epoch") or len(bundle.train)), len(bundle.train))
    ml_steps = ml_shapes * int(ml["batches_per_shape"])
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    log.info(
        "%s on %s: %d view pairs (%d steps/epoch), %d SymML shapes (%d steps/epoch)",
        args.encoder, name, n_pairs, cl_steps, len(bundle.train), ml_steps,
    )  # fmt: skip
    probe = probe_step_seconds(params, bundle, device)
    log.info("seconds per step: symcl %.4f, symml %.4f", probe["symcl"], probe["symml"])
    budget = args.minutes * 60.0 - (time.perf_counter() - started)
    epochs = {
        "symcl": args.symcl_epochs or fitted_epochs(SYMCL_SHARE * budget, cl_steps, probe["symcl"]),
        "symml": args.symml_epochs
        or fitted_epochs((1 - SYMCL_SHARE) * budget, ml_steps, probe["symml"]),
    }
    cl["epochs"], ml["epochs"] = epochs["symcl"], epochs["symml"]
    # The paper warms up over 5 of 500 epochs (1 of 50 for SymML): keep that share.
    cl["warmup_epochs"] = min(float(cl["warmup_epochs"]), max(0.25, 0.01 * epochs["symcl"]))
    ml["warmup_epochs"] = min(float(ml["warmup_epochs"]), max(0.25, 0.02 * epochs["symml"]))
    log.info("epochs: symcl %d, symml %d", epochs["symcl"], epochs["symml"])
    seconds = {}
    with tempfile.TemporaryDirectory(prefix="gpu_train-") as work:
        work_dir = Path(work)
        for method in ("symcl", "symml"):
            begin = time.perf_counter()
            run_dir = work_dir / method
            if method == "symcl":
                train_symcl(
                    bundle.views, run_dir, params=params, validation=bundle.validation,
                    device=device,
                )  # fmt: skip
            else:
                init = work_dir / "symcl" / "encoder.pt" if ml["init"] == "symcl" else None
                train_symml(
                    bundle.train, run_dir, params=params, init=init,
                    validation=bundle.validation, device=device,
                )  # fmt: skip
            seconds[method] = time.perf_counter() - begin
            target = args.out / method
            target.mkdir(exist_ok=True)
            for file in ("encoder.pt", "train_log.parquet"):
                shutil.copyfile(run_dir / file, target / file)
            log.info("%s: %.0f s -> %s", method, seconds[method], target)
    record = {
        "device": name,
        "torch": torch.__version__,
        "encoder": args.encoder,
        "train_params": params,
        "step_seconds": probe,
        "epochs": epochs,
        "seconds": seconds,
        "total_seconds": time.perf_counter() - started,
        "bundle": {
            k: bundle.meta.get(k) for k in ("keys", "overlays", "train_overlays", "view_dtype")
        },
        "bundle_config": bundle.meta.get("config"),
        "command": " ".join(sys.argv),
    }
    (args.out / "gpu_train.json").write_text(json.dumps(record, indent=2, default=str))
    log.info("done in %.0f s", record["total_seconds"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    packer = sub.add_parser("pack", help="write gpu/bundle.npz from a config's data stages")
    packer.add_argument("--configfile", type=Path, nargs="+", default=[], help="config overlays")
    packer.add_argument("--out", type=Path, default=REPO / "gpu", help="default: gpu/")
    packer.add_argument("--view-dtype", choices=("float16", "float32"), default="float16")
    packer.add_argument("--no-wheels", action="store_true", help="skip the pip download")
    packer.add_argument(
        "--train-config",
        type=Path,
        nargs="+",
        default=[REPO / "config" / "paper.yaml"],
        help="overlays whose train section the GPU run uses (default: config/paper.yaml)",
    )
    trainer = sub.add_parser("train", help="train both methods from a bundle (on the GPU)")
    trainer.add_argument("bundle", type=Path)
    trainer.add_argument("--out", type=Path, required=True, help="receives the results")
    trainer.add_argument("--minutes", type=float, default=9.0, help="time budget of training")
    trainer.add_argument("--symcl-epochs", type=int, help="fixed epochs instead of the budget")
    trainer.add_argument("--symml-epochs", type=int, help="fixed epochs instead of the budget")
    trainer.add_argument("--encoder", choices=("paper", "fast"), default="paper")
    trainer.add_argument("--device", default="auto", help="auto (CUDA when present), cpu, cuda")
    args = parser.parse_args()
    try:
        if args.command == "pack":
            pack(args.configfile, args.train_config, args.out, args.view_dtype, not args.no_wheels)
        else:
            train(args)
    except InputError as error:
        raise SystemExit(f"gpu_train: error: {error}") from None


if __name__ == "__main__":
    main()
