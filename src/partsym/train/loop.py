"""The training loop of the patch encoder: SymCL (contrastive) and SymML (metric learning on d_ICP).

Two stages, one loop (paper §3.3):

* **SymCL** (:func:`train_symcl`) -- NT-Xent over batches of SymCL view pairs
  ``(B, 2, N, 3)``, mixed across all training shapes.
* **SymML** (:func:`train_symml`) -- the log-ratio loss between latent distances
  and precomputed d_ICP, over every triplet of a batch of ``batch_patches``
  patches of one shape (:class:`~partsym.train.data.IcpShape`); optionally
  starting from SymCL weights.

The losses are in :mod:`.losses`, the validation metrics (run on the validation
shapes at every epoch end) in :mod:`.metrics`. Both stages use AdamW with a linear
warm-up and a cosine decay of the learning rate (:func:`learning_rate`, a pure
function of the step), seeded shuffling (``torch.Generator``), and periodic resume
checkpoints in ``out_dir/checkpoints/`` (:mod:`.checkpoints`; outside the declared
outputs ``encoder.pt`` and ``train_log.parquet``). A rerun continues from the latest
valid checkpoint; on a CPU the final weights of an interrupted and resumed run are
bit-identical to an uninterrupted one. :func:`save_untrained_encoder` writes the
seeded, untrained baseline and :func:`read_train_log` reads a training log. See
``docs/training.md``.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np
import torch

from partsym.errors import InputError
from partsym.io.store import atomic_path
from partsym.nn.descriptor_head import DescriptorHead, DescriptorHeadConfig
from partsym.nn.encoder import EncoderConfig, PatchEncoder, embed
from partsym.nn.weights import load_encoder, save_encoder
from partsym.train.checkpoints import (
    CHECKPOINT_DIR,
    latest_checkpoint,
    rng_state,
    set_rng_state,
    write_checkpoint,
)
from partsym.train.data import IcpShape, data_fingerprint, file_sha256, stack_views
from partsym.train.losses import log_ratio_loss, nt_xent_loss
from partsym.train.metrics import retrieval_metrics
from partsym.train.views import ViewSet

log = logging.getLogger(__name__)

#: What the loops train: a VN-DGCNN or the learned descriptor metric.
Encoder = PatchEncoder | DescriptorHead


LOG_COLUMNS = ("step", "epoch", "loss", "lr", "val_spearman", "val_auroc", "val_map")


# ----------------------------------------------------------------- configuration
#: ``train.encoder`` choices: the VN-DGCNN's two sizes and the learned descriptor metric.
ENCODERS = ("fast", "paper", "descriptor-mlp")


def encoder_config(name: str) -> EncoderConfig | DescriptorHeadConfig:
    """``"fast"`` -> ``EncoderConfig()``, ``"paper"`` -> ``EncoderConfig.paper()``,
    ``"descriptor-mlp"`` -> ``DescriptorHeadConfig()`` (:mod:`partsym.nn.descriptor_head`)."""
    if name == "fast":
        return EncoderConfig()
    if name == "paper":
        return EncoderConfig.paper()
    if name == "descriptor-mlp":
        return DescriptorHeadConfig()
    raise InputError(None, f"train.encoder must be one of {', '.join(ENCODERS)}, got {name!r}")


def build_encoder(config: EncoderConfig | DescriptorHeadConfig) -> Encoder:
    """The module a config describes."""
    if isinstance(config, DescriptorHeadConfig):
        return DescriptorHead(config)
    return PatchEncoder(config)


def resolve_device(device: str | torch.device | None) -> torch.device:
    """``"auto"`` (or None) -> CUDA when available, else CPU; anything else as given."""
    if device is None or device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise InputError(None, "train.device is 'cuda' but no CUDA device is available")
    return device


def learning_rate(step: int, total_steps: int, warmup_steps: int, base_lr: float) -> float:
    """Linear warm-up to ``base_lr`` over ``warmup_steps``, then cosine decay to 0.

    A pure function of the step, so a checkpoint's step is the schedule's whole state.
    The warm-up starts at ``base_lr / warmup_steps`` (not 0) so that no step is wasted.
    """
    if warmup_steps > 0 and step < warmup_steps:
        return base_lr * (step + 1) / warmup_steps
    decay_steps = max(total_steps - warmup_steps, 1)
    progress = min(max(step - warmup_steps, 0) / decay_steps, 1.0)
    return base_lr * 0.5 * (1.0 + math.cos(math.pi * progress))


# ------------------------------------------------------------------- untrained
def untrained_encoder(params: dict) -> Encoder:
    """The encoder as initialised under ``params["seed"]`` (the "untrained" baseline;
    for ``descriptor-mlp``, the descriptor itself)."""
    torch.manual_seed(int(params.get("seed", 0)))
    return build_encoder(encoder_config(params.get("encoder", "fast"))).eval()


def save_untrained_encoder(params: dict, path: str | os.PathLike) -> Path:
    """Write :func:`untrained_encoder` with its provenance (method, seed, encoder)."""
    model = untrained_encoder(params)
    extra = {
        "method": "untrained",
        "params": {k: params.get(k) for k in ("seed", "encoder")},
        "fingerprint": None,
        "epochs": 0,
        "validation": {},
    }
    return save_encoder(model, path, extra=extra)


# ------------------------------------------------------------------- the loop
_BatchT = TypeVar("_BatchT")


@dataclass
class _Task(Generic[_BatchT]):
    """What differs between SymCL and SymML inside the shared loop."""

    method: str
    epochs: int
    steps_per_epoch: int
    lr: float
    weight_decay: float
    warmup_epochs: float
    #: (epoch's generator) -> the epoch's batches, drawn at the epoch's start.
    batches: Callable[[torch.Generator], list[_BatchT]]
    #: (model, batch, device) -> scalar loss.
    loss: Callable[[Encoder, _BatchT, torch.device], torch.Tensor]


def _validate(model: Encoder, shapes: Sequence[IcpShape], device: torch.device) -> dict:
    if not shapes:
        return {"spearman": math.nan, "auroc": math.nan, "map": math.nan}
    metrics = [retrieval_metrics(embed(s.patches, model, device=device), s.matrix) for s in shapes]
    # NaN-aware mean: a shape without symmetric pairs has no AUROC but still a Spearman.
    averaged = {}
    for key in ("spearman", "auroc", "map"):
        finite = [m[key] for m in metrics if not math.isnan(m[key])]
        averaged[key] = float(np.mean(finite)) if finite else math.nan
    return averaged


def _json_number(value: float) -> float | None:
    return None if value is None or math.isnan(value) else float(value)


def _run(
    task: _Task[Any],
    model: Encoder,
    out_dir: str | os.PathLike,
    *,
    params: dict,
    fingerprint: str,
    validation: Sequence[IcpShape],
    device: torch.device,
    progress: bool,
    on_epoch_end: Callable[[int, dict], None] | None,
) -> Path:
    from tqdm import tqdm

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    seed = int(params.get("seed", 0))
    checkpoint_every = int(params.get("checkpoint_every", 1))
    total_steps = task.epochs * task.steps_per_epoch
    warmup_steps = round(task.warmup_epochs * task.steps_per_epoch)
    identity = data_fingerprint(
        [
            f"method:{task.method}",
            f"params:{json.dumps(params, sort_keys=True, default=str)}",
            f"data:{fingerprint}",
        ]
    )
    # Nothing draws from the global generator today (no dropout in the default
    # encoder); seeding it anyway keeps a config with dropout deterministic.
    torch.manual_seed(seed)
    model.to(device).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=task.lr, weight_decay=task.weight_decay)
    generator = torch.Generator().manual_seed(seed)
    records: dict[str, list] = {column: [] for column in LOG_COLUMNS}
    start_epoch = 0
    checkpoint = latest_checkpoint(out_dir, identity)
    start: dict | None = None
    if checkpoint is not None:
        # absent from a checkpoint written before the start was validated
        start = checkpoint.get("validation_start")
        model.load_state_dict(checkpoint["model"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        set_rng_state(checkpoint["rng"], generator)
        # A checkpoint from before a column existed has it as NaN (unmeasured).
        steps_done = len(checkpoint["log"]["step"])
        records = {column: list(checkpoint["log"].get(column, [math.nan] * steps_done))
                   for column in LOG_COLUMNS}  # fmt: skip
        start_epoch = int(checkpoint["epoch"])
    elif (out_dir / CHECKPOINT_DIR).exists():
        log.info("no usable checkpoint in %s; training from the start", out_dir / CHECKPOINT_DIR)
    if checkpoint is None:
        # The model before its first step: what the curve rises from (for a
        # descriptor-mlp head, the descriptor itself). Draws no random number.
        start = _validate(model, validation, device)
        model.train()
        log.info(
            "%s before training: val spearman %.3f, val auroc %.3f, val map %.3f",
            task.method, start["spearman"], start["auroc"], start["map"],
        )  # fmt: skip
    log.info(
        "%s: %d epochs x %d steps on %s (from epoch %d)",
        task.method,
        task.epochs,
        task.steps_per_epoch,
        device,
        start_epoch,
    )
    epochs = tqdm(
        range(start_epoch, task.epochs),
        desc=task.method,
        unit="epoch",
        disable=not progress,
        initial=start_epoch,
        total=task.epochs,
    )
    for epoch in epochs:
        model.train()
        # Steps too: an epoch of the release recipe is 10-25 minutes on one core.
        steps = tqdm(
            task.batches(generator),
            desc=f"{task.method} epoch {epoch + 1}",
            unit="step",
            total=task.steps_per_epoch,
            leave=False,
            disable=not progress,
        )
        for batch_index, batch in enumerate(steps):
            step = epoch * task.steps_per_epoch + batch_index
            lr = learning_rate(step, total_steps, warmup_steps, task.lr)
            for group in optimizer.param_groups:
                group["lr"] = lr
            optimizer.zero_grad(set_to_none=True)
            loss = task.loss(model, batch, device)
            loss.backward()
            optimizer.step()
            for column, value in zip(
                LOG_COLUMNS,
                (step, epoch, float(loss.detach()), lr, math.nan, math.nan, math.nan),
                strict=True,
            ):
                records[column].append(value)
        metrics = _validate(model, validation, device)
        records["val_spearman"][-1] = metrics["spearman"]
        records["val_auroc"][-1] = metrics["auroc"]
        records["val_map"][-1] = metrics["map"]
        epoch_losses = records["loss"][-task.steps_per_epoch :]
        log.info(
            "%s epoch %d/%d: loss %.4f, val spearman %.3f, val auroc %.3f, val map %.3f",
            task.method,
            epoch + 1,
            task.epochs,
            float(np.mean(epoch_losses)),
            metrics["spearman"],
            metrics["auroc"],
            metrics["map"],
        )
        epochs.set_postfix(loss=f"{np.mean(epoch_losses):.4f}", auroc=f"{metrics['auroc']:.3f}")
        done = epoch + 1
        if done % checkpoint_every == 0 or done == task.epochs:
            write_checkpoint(
                out_dir,
                done,
                {
                    "identity": identity,
                    "epoch": done,
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "rng": rng_state(generator),
                    "log": records,
                    "validation_start": start,
                },
            )
        if on_epoch_end is not None:
            on_epoch_end(done, metrics)
    model.eval()
    final = {
        "spearman": _json_number(records["val_spearman"][-1]) if records["step"] else None,
        "auroc": _json_number(records["val_auroc"][-1]) if records["step"] else None,
        "map": _json_number(records["val_map"][-1]) if records["step"] else None,
    }
    extra = {
        "method": task.method,
        "params": params,
        "fingerprint": fingerprint,
        "epochs": task.epochs,
        "validation": final,
        "validation_start": (
            None if start is None else {k: _json_number(v) for k, v in start.items()}
        ),
        "validation_shapes": [s.sid for s in validation],
    }
    _write_log(out_dir / "train_log.parquet", records, extra)
    path = save_encoder(model, out_dir / "encoder.pt", extra=extra)
    log.info("%s: wrote %s (val %s)", task.method, path, final)
    return path


def _write_log(path: Path, records: dict[str, list], extra: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table(
        {
            "step": pa.array(records["step"], pa.int64()),
            "epoch": pa.array(records["epoch"], pa.int32()),
            "loss": pa.array(records["loss"], pa.float64()),
            "lr": pa.array(records["lr"], pa.float64()),
            "val_spearman": pa.array(records["val_spearman"], pa.float64()),
            "val_auroc": pa.array(records["val_auroc"], pa.float64()),
            "val_map": pa.array(records["val_map"], pa.float64()),
        }
    )
    table = table.replace_schema_metadata({"partsym": json.dumps(extra, sort_keys=True)})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read_train_log(path: str | os.PathLike):
    """A ``train_log.parquet`` as a DataFrame, with its provenance in ``.attrs["partsym"]``."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    frame = table.to_pandas()
    meta = table.schema.metadata or {}
    frame.attrs["partsym"] = json.loads(meta.get(b"partsym", b"{}"))
    return frame


def _prepare(params: dict, device, threads: int | None) -> torch.device:
    if threads is not None:
        torch.set_num_threads(max(1, int(threads)))
    return resolve_device(device if device is not None else params.get("device", "auto"))


# ----------------------------------------------------------------------- SymCL
def train_symcl(
    views: Mapping[str, ViewSet] | Sequence[ViewSet],
    out_dir: str | os.PathLike,
    *,
    params: dict,
    validation: Sequence[IcpShape] = (),
    device: str | torch.device | None = None,
    progress: bool = True,
    threads: int | None = None,
    on_epoch_end: Callable[[int, dict], None] | None = None,
) -> Path:
    """Train SymCL: NT-Xent over the view pairs of all given view sets, shuffled together.

    Parameters
    ----------
    views : mapping of name to ViewSet, or sequence of ViewSet
        The training shapes' SymCL view pairs; the workflow reads them with
        :func:`partsym.io.artefacts.read_view_stores`, named by store.
    out_dir : path
        Receives ``encoder.pt``, ``train_log.parquet`` and ``checkpoints/``.
    params : dict
        The config's ``train`` section: ``seed``, ``encoder``, ``checkpoint_every``,
        ``device`` and ``symcl`` with ``epochs, batch_size, lr, weight_decay,
        temperature, warmup_epochs`` and optionally ``pairs_per_epoch`` (a random
        subset of the pairs per epoch, as the paper's 10k; default all).
    validation : sequence of IcpShape
        Retrieval metrics on these are logged at each epoch end.
    device : str or torch.device, optional
        Overrides ``params["device"]``; "auto" = CUDA when available, else CPU.
    progress : bool
        tqdm progress bar.
    threads : int, optional
        ``torch.set_num_threads`` (a workflow job passes its threads).
    on_epoch_end : callable, optional
        ``f(epochs_done, validation_metrics)`` after each epoch's checkpoint; an
        exception raised there interrupts training (used to test resumption).

    Returns
    -------
    Path
        ``out_dir/encoder.pt``.
    """
    config = params["symcl"]
    run_device = _prepare(params, device, threads)
    stacked, entries = stack_views(views)
    views_t = torch.from_numpy(stacked)
    n_pairs, batch_size = len(stacked), int(config["batch_size"])
    # The paper's epoch is a random 10k of all pairs; null = every pair once.
    per_epoch = min(int(config.get("pairs_per_epoch") or n_pairs), n_pairs)
    # A last batch of one pair has no negatives; it is dropped.
    steps = per_epoch // batch_size + (1 if per_epoch % batch_size >= 2 else 0)
    if steps == 0:
        raise InputError(None, f"{per_epoch} view pair(s): at least 2 are needed for NT-Xent")
    temperature = float(config["temperature"])

    def batches(generator: torch.Generator) -> list:
        order = torch.randperm(n_pairs, generator=generator)[:per_epoch]
        return [order[i * batch_size : (i + 1) * batch_size] for i in range(steps)]

    def loss(model: Encoder, rows: torch.Tensor, device: torch.device) -> torch.Tensor:
        pairs = views_t[rows].to(device)  # (B, 2, N, 3)
        z = model(torch.cat([pairs[:, 0], pairs[:, 1]]))
        return nt_xent_loss(z[: len(rows)], z[len(rows) :], temperature)

    task = _Task(
        method="symcl",
        epochs=int(config["epochs"]),
        steps_per_epoch=steps,
        lr=float(config["lr"]),
        weight_decay=float(config["weight_decay"]),
        warmup_epochs=float(config["warmup_epochs"]),
        batches=batches,
        loss=loss,
    )
    log.info("symcl: %d view pairs from %d stores", n_pairs, len(entries))
    model = untrained_encoder(params).train()
    fingerprint = data_fingerprint(entries + [f"val:{s.sid}:{s.digest()}" for s in validation])
    return _run(
        task,
        model,
        out_dir,
        params=params,
        fingerprint=fingerprint,
        validation=validation,
        device=run_device,
        progress=progress,
        on_epoch_end=on_epoch_end,
    )


# ----------------------------------------------------------------------- SymML
def train_symml(
    icp_shapes: Sequence[IcpShape],
    out_dir: str | os.PathLike,
    *,
    params: dict,
    init: str | os.PathLike | None = None,
    validation: Sequence[IcpShape] = (),
    device: str | torch.device | None = None,
    progress: bool = True,
    threads: int | None = None,
    on_epoch_end: Callable[[int, dict], None] | None = None,
) -> Path:
    """Train SymML: log-ratio loss against d_ICP, batches of patches of one shape.

    Each epoch draws, for every shape, ``batches_per_shape`` batches of
    ``batch_patches`` distinct patches (all patches if the shape has fewer), and
    visits the batches of all shapes in a shuffled order.

    Parameters
    ----------
    icp_shapes : sequence of IcpShape
        Training shapes (:func:`load_icp_shapes`).
    init : path, optional
        Encoder file to start from (SymCL's ``encoder.pt``); its config is used and
        must match ``params["encoder"]``. Default: a fresh seeded encoder.
    params : dict
        As for :func:`train_symcl`, with ``symml``: ``epochs, batch_patches,
        batches_per_shape, lr, weight_decay, warmup_epochs`` and optionally
        ``shapes_per_epoch`` (a random subset of the shapes per epoch; default all).

    Other parameters and the return value are as for :func:`train_symcl`.
    """
    config = params["symml"]
    run_device = _prepare(params, device, threads)
    shapes = list(icp_shapes)
    if not shapes:
        raise InputError(None, "no ICP shapes to train SymML on")
    batch_patches, per_shape = int(config["batch_patches"]), int(config["batches_per_shape"])
    patches_t = [torch.from_numpy(s.patches) for s in shapes]
    matrices_t = [torch.from_numpy(s.matrix) for s in shapes]
    # The paper's epoch visits a random 10k shapes; null = every shape once.
    shapes_per_epoch = min(int(config.get("shapes_per_epoch") or len(shapes)), len(shapes))
    steps = shapes_per_epoch * per_shape

    def batches(generator: torch.Generator) -> list:
        drawn = []
        chosen = torch.randperm(len(shapes), generator=generator)[:shapes_per_epoch]
        for index in sorted(chosen.tolist()):
            n = len(shapes[index].patches)
            for _ in range(per_shape):
                drawn.append((index, torch.randperm(n, generator=generator)[:batch_patches]))
        order = torch.randperm(len(drawn), generator=generator)
        return [drawn[i] for i in order.tolist()]

    def loss(model: Encoder, batch: tuple, device: torch.device) -> torch.Tensor:
        index, rows = batch
        z = model(patches_t[index][rows].to(device))
        target = matrices_t[index][rows][:, rows].to(device)
        return log_ratio_loss(z, target)

    task = _Task(
        method="symml",
        epochs=int(config["epochs"]),
        steps_per_epoch=steps,
        lr=float(config["lr"]),
        weight_decay=float(config["weight_decay"]),
        warmup_epochs=float(config["warmup_epochs"]),
        batches=batches,
        loss=loss,
    )
    entries = [f"{s.sid}:{s.digest()}" for s in shapes]
    entries += [f"val:{s.sid}:{s.digest()}" for s in validation]
    if init is not None:
        model = load_encoder(init).train()
        expected = encoder_config(params.get("encoder", "fast"))
        if model.config != expected:
            raise InputError(init, "init encoder's config differs from train.encoder")
        entries.append(f"init:{file_sha256(model.provenance['source'])}")
    else:
        model = untrained_encoder(params).train()
    log.info(
        "symml: %d shapes, %d batches of %d patches per epoch", len(shapes), steps, batch_patches
    )
    return _run(
        task,
        model,
        out_dir,
        params=params,
        fingerprint=data_fingerprint(entries),
        validation=validation,
        device=run_device,
        progress=progress,
        on_epoch_end=on_epoch_end,
    )
