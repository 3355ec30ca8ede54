"""Training the patch encoder: SymCL (contrastive) and SymML (metric learning on d_ICP).

Two stages, one loop (paper §3.3):

* **SymCL** — NT-Xent (normalised temperature-scaled cross entropy, cosine
  similarity) over batches of SymCL view pairs, mixed across all training shapes.
  The two views of one centre are the positive pair; every other view in the
  batch is a negative.
* **SymML** — the log-ratio loss (paper eq. 8, after Kim et al. 2019) between
  latent distances and precomputed d_ICP, over every triplet of a batch of
  ``batch_patches`` patches of one shape; optionally starting from SymCL weights.

Both use AdamW with a linear warm-up and a cosine decay of the learning rate,
seeded shuffling (``torch.Generator``), and periodic resume checkpoints in
``out_dir/checkpoints/`` (outside the declared outputs ``encoder.pt`` and
``train_log.parquet``). A rerun continues from the latest valid checkpoint; on a
CPU the final weights of an interrupted and resumed run are bit-identical to an
uninterrupted one. See ``docs/training.md``.

Latent distance is the cosine distance ``1 - cos(z_a, z_b)`` throughout. The
paper writes eq. 8 with "sim", but uses sim as a quantity that is *small* for
symmetric patches (``sim(z_i, z_j) <= delta_sym``, §4.1), i.e. a distance; a
ratio of similarities could not match a ratio of distances (it would have to be
inverted, and cosine similarity can be negative). For unit vectors the cosine
distance is half the squared Euclidean distance Kim et al. use, so the ratio is
the same.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from scipy.stats import rankdata

from partsym.errors import InputError
from partsym.icp import DELTA_SIM
from partsym.io.store import ShapeFailed, array_digest, atomic_path
from partsym.nn.encoder import EncoderConfig, PatchEncoder, embed, load_encoder, save_encoder
from partsym.patches import ViewSet, read_view_store

__all__ = [
    "IcpShape",
    "LATENT_EPS",
    "TARGET_EPS",
    "cosine_distance_matrix",
    "encoder_config",
    "learning_rate",
    "load_icp_shape",
    "load_icp_shapes",
    "log_ratio_loss",
    "nt_xent_loss",
    "read_train_log",
    "resolve_device",
    "retrieval_metrics",
    "save_untrained_encoder",
    "train_symcl",
    "train_symml",
    "untrained_encoder",
]

log = logging.getLogger("partsym.train")

#: Added to latent cosine distances before the log in the log-ratio loss: a pair
#: embedded at exactly the same point must not give log(0).
LATENT_EPS = 1e-6
#: Added to d_ICP before the log. Distances below ~1e-4 are at the level of the
#: FPS discretisation of two copies of one patch, so their ratios carry no
#: information; the offset keeps such pairs from dominating the loss.
TARGET_EPS = 1e-4

CHECKPOINT_MAGIC = b"partsym.train-checkpoint/1\n"
CHECKPOINT_DIR = "checkpoints"
#: Checkpoints kept: the newest and one older, the fallback if the newest is damaged.
CHECKPOINTS_KEPT = 2
LOG_COLUMNS = ("step", "epoch", "loss", "lr", "val_spearman", "val_auroc")


# ----------------------------------------------------------------- configuration
def encoder_config(name: str) -> EncoderConfig:
    """``"fast"`` -> ``EncoderConfig()``, ``"paper"`` -> ``EncoderConfig.paper()``."""
    if name == "fast":
        return EncoderConfig()
    if name == "paper":
        return EncoderConfig.paper()
    raise InputError(None, f"train.encoder must be 'fast' or 'paper', got {name!r}")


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


# ------------------------------------------------------------------------- losses
def nt_xent_loss(z1: torch.Tensor, z2: torch.Tensor, temperature: float) -> torch.Tensor:
    """NT-Xent (paper eq. 6-7), averaged over all 2N views of N pairs.

    Parameters
    ----------
    z1, z2 : (N, d) float
        Embeddings of the first and second view of each pair (need not be unit
        vectors: cosine similarity normalises them).
    temperature : float
        tau > 0.

    Returns
    -------
    () float
        ``mean_i -log(exp(s_ip / tau) / sum_{k != i} exp(s_ik / tau))`` with ``p``
        the other view of ``i``'s pair and ``s`` the cosine similarity.
    """
    if z1.shape != z2.shape or z1.dim() != 2:
        raise ValueError(f"z1, z2 must both be (N, d), got {tuple(z1.shape)}, {tuple(z2.shape)}")
    n = z1.shape[0]
    z = F.normalize(torch.cat([z1, z2]), dim=-1)
    logits = z @ z.T / temperature
    # k != i: a view is never its own negative.
    logits = logits.masked_fill(torch.eye(2 * n, dtype=torch.bool, device=z.device), -math.inf)
    partner = torch.cat([torch.arange(n, 2 * n), torch.arange(n)]).to(z.device)
    return F.cross_entropy(logits, partner)


def cosine_distance_matrix(z: torch.Tensor) -> torch.Tensor:
    """``1 - cos(z_a, z_b)`` for all pairs: ``(n, d) -> (n, n)``, in [0, 2]."""
    unit = F.normalize(z, dim=-1)
    return (1.0 - unit @ unit.T).clamp_min(0.0)


def log_ratio_loss(
    z: torch.Tensor,
    target: torch.Tensor,
    *,
    latent_eps: float = LATENT_EPS,
    target_eps: float = TARGET_EPS,
) -> torch.Tensor:
    """Log-ratio loss (paper eq. 8) over every triplet of one batch, averaged.

    For an anchor ``a`` and two other, distinct patches ``i``, ``j``::

        (log (D(a,i) + e_z) / (D(a,j) + e_z) - log (d(a,i) + e_d) / (d(a,j) + e_d))^2

    with ``D`` the latent cosine distance and ``d`` the target (d_ICP). The term
    is symmetric in ``i, j``, so each unordered pair is counted once.

    Parameters
    ----------
    z : (m, d) float
        Embeddings of the batch's patches, m >= 3.
    target : (m, m) float
        d_ICP between them (the sub-matrix of the shape's matrix).
    latent_eps, target_eps : float
        Offsets inside the logs (:data:`LATENT_EPS`, :data:`TARGET_EPS`).

    Returns
    -------
    () float
    """
    m = z.shape[0]
    if m < 3 or target.shape != (m, m):
        raise ValueError(f"need m >= 3 embeddings and an (m, m) target, got {tuple(target.shape)}")
    log_latent = torch.log(cosine_distance_matrix(z) + latent_eps)  # (m, m)
    log_target = torch.log(target.to(z.dtype) + target_eps)
    # diff[a, i, j] = (log D_ai - log D_aj) - (log d_ai - log d_aj)
    residual = log_latent - log_target
    diff = residual.unsqueeze(2) - residual.unsqueeze(1)
    index = torch.arange(m, device=z.device)
    a, i, j = index.view(m, 1, 1), index.view(1, m, 1), index.view(1, 1, m)
    valid = (i < j) & (i != a) & (j != a)
    return diff.pow(2)[valid].mean()


# ------------------------------------------------------------------------ metrics
def retrieval_metrics(
    embeddings: np.ndarray, matrix: np.ndarray, delta: float = DELTA_SIM
) -> dict[str, float]:
    """How well latent distances rank the d_ICP of a shape's patches.

    Parameters
    ----------
    embeddings : (n, d) float
    matrix : (n, n) float
        d_ICP between the same patches.
    delta : float
        A pair with d_ICP <= delta is "symmetric" (default
        :data:`partsym.icp.DELTA_SIM`).

    Returns
    -------
    dict
        ``spearman``: Spearman rank correlation between latent cosine distance and
        d_ICP over the pairs i < j; ``auroc``: area under the ROC curve of the
        negated latent distance as a score for the symmetric pairs against the
        others (ties count one half). Either is NaN where undefined (fewer than two
        pairs or a constant variable; no symmetric or no non-symmetric pair).
    """
    embeddings = np.asarray(embeddings, dtype=np.float64)
    matrix = np.asarray(matrix, dtype=np.float64)
    n = len(embeddings)
    if embeddings.ndim != 2 or matrix.shape != (n, n):
        raise InputError(
            None,
            f"need (n, d) embeddings and an (n, n) matrix, got {embeddings.shape}, {matrix.shape}",
        )
    unit = embeddings / np.maximum(np.linalg.norm(embeddings, axis=1, keepdims=True), 1e-12)
    upper = np.triu_indices(n, k=1)
    latent = (1.0 - unit @ unit.T)[upper]
    target = matrix[upper]
    spearman = math.nan
    if len(target) >= 2:
        latent_rank, target_rank = rankdata(latent), rankdata(target)
        if latent_rank.std() > 0 and target_rank.std() > 0:
            spearman = float(np.corrcoef(latent_rank, target_rank)[0, 1])
    positive = target <= delta
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    auroc = math.nan
    if n_pos and n_neg:
        # Mann-Whitney: the AUROC is the normalised rank sum of the positives' scores.
        ranks = rankdata(-latent)
        auroc = float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))
    return {"spearman": spearman, "auroc": auroc}


# ---------------------------------------------------------------------- ICP data
@dataclass
class IcpShape:
    """One shape's patches and the d_ICP matrix between them (SymML's supervision).

    Attributes
    ----------
    sid : str
    patches : (n, N, 3) float32
        Patch points in cloud coordinates (the encoder normalises them).
    matrix : (n, n) float64
        d_ICP between the patches.
    """

    sid: str
    patches: np.ndarray
    matrix: np.ndarray

    def __post_init__(self) -> None:
        self.patches = np.ascontiguousarray(self.patches, dtype=np.float32)
        self.matrix = np.ascontiguousarray(self.matrix, dtype=np.float64)
        n = len(self.patches)
        if self.patches.ndim != 3 or self.patches.shape[-1] != 3 or n < 3:
            raise InputError(
                None, f"{self.sid}: patches must be (n >= 3, N, 3), got {self.patches.shape}"
            )
        if self.matrix.shape != (n, n) or not np.isfinite(self.matrix).all():
            raise InputError(None, f"{self.sid}: matrix must be a finite ({n}, {n}) array")

    def digest(self) -> str:
        return array_digest({"patches": self.patches, "matrix": self.matrix})


def load_icp_shape(
    cloud_path: str | os.PathLike, patch_path: str | os.PathLike, icp_path: str | os.PathLike
) -> IcpShape:
    """Rebuild the patches an ICP store was computed on, with its matrix.

    Uses the ``patches`` count and ``size`` recorded in the ICP store's params.

    Raises
    ------
    ShapeFailed
        Any of the three stores is a failure record.
    InputError
        A store is missing or inconsistent (e.g. other centres than the ICP store's).
    """
    from partsym.pipeline import icp_patch_clouds, read_icp_store

    matrix, centres, params = read_icp_store(icp_path)
    clouds, patch_centres = icp_patch_clouds(
        cloud_path, patch_path, int(params["n_patches"]), int(params["size"])
    )
    if not np.array_equal(np.asarray(patch_centres), np.asarray(centres)):
        raise InputError(icp_path, f"patch centres differ from those of {patch_path}")
    return IcpShape(Path(icp_path).name.removesuffix(".zarr"), np.stack(clouds), matrix)


def load_icp_shapes(triples: Iterable[tuple]) -> list[IcpShape]:
    """:func:`load_icp_shape` over ``(cloud, patches, icp)`` path triples; failed shapes skipped."""
    shapes = []
    for cloud_path, patch_path, icp_path in triples:
        try:
            shapes.append(load_icp_shape(cloud_path, patch_path, icp_path))
        except ShapeFailed as failed:
            log.warning("skipping %s: upstream stage failed: %s", icp_path, failed.message)
    return shapes


def _read_views(view_stores: Iterable) -> tuple[np.ndarray, list[str]]:
    """All view pairs of the readable stores: ``(P, 2, N, 3)`` and ``name:digest`` entries."""
    arrays, entries = [], []
    for store in view_stores:
        if isinstance(store, ViewSet):
            views, name = store.views, "viewset"
        else:
            try:
                views = read_view_store(store).views
            except ShapeFailed as failed:
                log.warning("skipping %s: upstream stage failed: %s", store, failed.message)
                continue
            name = Path(store).name.removesuffix(".zarr")
        views = np.ascontiguousarray(views, dtype=np.float32)
        if views.ndim != 4 or views.shape[1] != 2 or views.shape[-1] != 3:
            raise InputError(
                None if name == "viewset" else store,
                f"views must be (V, 2, N, 3), got {views.shape}",
            )
        if len(views):
            arrays.append(views)
            entries.append(f"{name}:{array_digest({'views': views})}")
    if not arrays:
        raise InputError(None, "no usable SymCL view pairs (every view store failed or is empty)")
    if len({a.shape[2] for a in arrays}) != 1:
        raise InputError(None, "view stores have different points per view")
    return np.concatenate(arrays), entries


def _fingerprint(entries: Iterable[str]) -> str:
    """SHA-256 over the sorted data entries (``name:digest``), so order does not matter."""
    digest = hashlib.sha256()
    for entry in sorted(entries):
        digest.update(entry.encode() + b"\n")
    return digest.hexdigest()


def _file_sha256(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------------- untrained
def untrained_encoder(params: dict) -> PatchEncoder:
    """The encoder as initialised under ``params["seed"]`` (the "untrained" baseline)."""
    torch.manual_seed(int(params.get("seed", 0)))
    return PatchEncoder(encoder_config(params.get("encoder", "fast"))).eval()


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


# --------------------------------------------------------------------- checkpoints
def _checkpoint_path(out_dir: Path, epoch: int) -> Path:
    return out_dir / CHECKPOINT_DIR / f"epoch-{epoch:05d}.pt"


def _write_checkpoint(out_dir: Path, epoch: int, payload: dict) -> None:
    """Checkpoint = magic line, SHA-256 of the body, body (torch.save); written atomically."""
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    body = buffer.getvalue()
    path = _checkpoint_path(out_dir, epoch)
    with atomic_path(path) as tmp:
        tmp.write_bytes(CHECKPOINT_MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" + body)
    old = sorted((out_dir / CHECKPOINT_DIR).glob("epoch-*.pt"))[:-CHECKPOINTS_KEPT]
    for stale in old:
        stale.unlink(missing_ok=True)


def _read_checkpoint(path: Path, identity: str) -> dict:
    """Read and verify one checkpoint; raises ValueError saying why it is unusable."""
    data = path.read_bytes()
    if not data.startswith(CHECKPOINT_MAGIC):
        raise ValueError("not a partsym training checkpoint")
    header_end = len(CHECKPOINT_MAGIC) + 65
    digest, body = (
        data[len(CHECKPOINT_MAGIC) : header_end - 1].decode(errors="replace"),
        data[header_end:],
    )
    if hashlib.sha256(body).hexdigest() != digest:
        raise ValueError("content does not match its checksum (truncated or damaged)")
    payload = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    if payload.get("identity") != identity:
        raise ValueError("made by another configuration or other data")
    return payload


def _latest_checkpoint(out_dir: Path, identity: str) -> dict | None:
    for path in sorted((out_dir / CHECKPOINT_DIR).glob("epoch-*.pt"), reverse=True):
        try:
            payload = _read_checkpoint(path, identity)
        except Exception as error:  # any damage means "not this one"; try an older one
            log.warning("ignoring checkpoint %s: %s", path, error)
            continue
        log.info("resuming from %s (epoch %d done)", path, payload["epoch"])
        return payload
    return None


# ------------------------------------------------------------------- the loop
@dataclass
class _Task:
    """What differs between SymCL and SymML inside the shared loop."""

    method: str
    epochs: int
    steps_per_epoch: int
    lr: float
    weight_decay: float
    warmup_epochs: float
    #: (epoch's generator) -> the epoch's batches, drawn at the epoch's start.
    batches: Callable[[torch.Generator], list]
    #: (model, batch, device) -> scalar loss.
    loss: Callable[[PatchEncoder, object, torch.device], torch.Tensor]


def _validate(model: PatchEncoder, shapes: Sequence[IcpShape], device: torch.device) -> dict:
    if not shapes:
        return {"spearman": math.nan, "auroc": math.nan}
    metrics = [retrieval_metrics(embed(s.patches, model, device=device), s.matrix) for s in shapes]
    # NaN-aware mean: a shape without symmetric pairs has no AUROC but still a Spearman.
    averaged = {}
    for key in ("spearman", "auroc"):
        finite = [m[key] for m in metrics if not math.isnan(m[key])]
        averaged[key] = float(np.mean(finite)) if finite else math.nan
    return averaged


def _rng_state(generator: torch.Generator) -> dict:
    state = {"torch": torch.get_rng_state(), "generator": generator.get_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict, generator: torch.Generator) -> None:
    torch.set_rng_state(state["torch"])
    generator.set_state(state["generator"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _json_number(value: float) -> float | None:
    return None if value is None or math.isnan(value) else float(value)


def _run(
    task: _Task,
    model: PatchEncoder,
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
    identity = _fingerprint(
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
    checkpoint = _latest_checkpoint(out_dir, identity)
    if checkpoint is not None:
        model.load_state_dict(checkpoint["model"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        _set_rng_state(checkpoint["rng"], generator)
        records = {column: list(checkpoint["log"][column]) for column in LOG_COLUMNS}
        start_epoch = int(checkpoint["epoch"])
    elif (out_dir / CHECKPOINT_DIR).exists():
        log.info("no usable checkpoint in %s; training from the start", out_dir / CHECKPOINT_DIR)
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
        for batch_index, batch in enumerate(task.batches(generator)):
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
                (step, epoch, float(loss.detach()), lr, math.nan, math.nan),
                strict=True,
            ):
                records[column].append(value)
        metrics = _validate(model, validation, device)
        records["val_spearman"][-1] = metrics["spearman"]
        records["val_auroc"][-1] = metrics["auroc"]
        epoch_losses = records["loss"][-task.steps_per_epoch :]
        log.info(
            "%s epoch %d/%d: loss %.4f, val spearman %.3f, val auroc %.3f",
            task.method,
            epoch + 1,
            task.epochs,
            float(np.mean(epoch_losses)),
            metrics["spearman"],
            metrics["auroc"],
        )
        epochs.set_postfix(loss=f"{np.mean(epoch_losses):.4f}", auroc=f"{metrics['auroc']:.3f}")
        done = epoch + 1
        if done % checkpoint_every == 0 or done == task.epochs:
            _write_checkpoint(
                out_dir,
                done,
                {
                    "identity": identity,
                    "epoch": done,
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "rng": _rng_state(generator),
                    "log": records,
                },
            )
        if on_epoch_end is not None:
            on_epoch_end(done, metrics)
    model.eval()
    final = {
        "spearman": _json_number(records["val_spearman"][-1]) if records["step"] else None,
        "auroc": _json_number(records["val_auroc"][-1]) if records["step"] else None,
    }
    extra = {
        "method": task.method,
        "params": params,
        "fingerprint": fingerprint,
        "epochs": task.epochs,
        "validation": final,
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
    view_stores: Sequence,
    out_dir: str | os.PathLike,
    *,
    params: dict,
    validation: Sequence[IcpShape] = (),
    device: str | torch.device | None = None,
    progress: bool = True,
    threads: int | None = None,
    on_epoch_end: Callable[[int, dict], None] | None = None,
) -> Path:
    """Train SymCL: NT-Xent over the view pairs of all given stores, shuffled together.

    Parameters
    ----------
    view_stores : sequence of path or ViewSet
        View stores (:func:`partsym.patches.read_view_store`); a failure record is
        skipped with a log line.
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
    views, entries = _read_views(view_stores)
    views_t = torch.from_numpy(views)
    n_pairs, batch_size = len(views), int(config["batch_size"])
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

    def loss(model: PatchEncoder, rows: torch.Tensor, device: torch.device) -> torch.Tensor:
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
    fingerprint = _fingerprint(entries + [f"val:{s.sid}:{s.digest()}" for s in validation])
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

    def loss(model: PatchEncoder, batch: tuple, device: torch.device) -> torch.Tensor:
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
        entries.append(f"init:{_file_sha256(model.provenance['source'])}")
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
        fingerprint=_fingerprint(entries),
        validation=validation,
        device=run_device,
        progress=progress,
        on_epoch_end=on_epoch_end,
    )
