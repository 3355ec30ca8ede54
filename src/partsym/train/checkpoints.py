"""Resume checkpoints of a training run, and the random state they carry.

A checkpoint ``out_dir/checkpoints/epoch-NNNNN.pt`` is a magic line
(:data:`CHECKPOINT_MAGIC`), the SHA-256 of the body and the body (``torch.save`` of
the model and optimizer states, the RNG states, the epoch and the log so far),
written atomically by :func:`write_checkpoint`, which keeps the newest
:data:`CHECKPOINTS_KEPT`. :func:`latest_checkpoint` returns the newest one whose
checksum verifies, that loads with ``weights_only=True`` and whose identity
(method, parameters, data fingerprint) is the run's, logging why it passes over any
other. :func:`rng_state` and :func:`set_rng_state` save and restore the torch, shuffle
generator and CUDA states, so a resumed run on a CPU ends bit-identical to an
uninterrupted one.
"""

from __future__ import annotations

import hashlib
import io
import logging
from pathlib import Path

import torch

from partsym.io.store import atomic_path

log = logging.getLogger(__name__)


CHECKPOINT_MAGIC = b"partsym.train-checkpoint/1\n"


CHECKPOINT_DIR = "checkpoints"


#: Checkpoints kept: the newest and one older, the fallback if the newest is damaged.
CHECKPOINTS_KEPT = 2


# --------------------------------------------------------------------- checkpoints
def _checkpoint_path(out_dir: Path, epoch: int) -> Path:
    return out_dir / CHECKPOINT_DIR / f"epoch-{epoch:05d}.pt"


def write_checkpoint(out_dir: Path, epoch: int, payload: dict) -> None:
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


def latest_checkpoint(out_dir: Path, identity: str) -> dict | None:
    for path in sorted((out_dir / CHECKPOINT_DIR).glob("epoch-*.pt"), reverse=True):
        try:
            payload = _read_checkpoint(path, identity)
        except Exception as error:  # any damage means "not this one"; try an older one
            log.warning("ignoring checkpoint %s: %s", path, error)
            continue
        log.info("resuming from %s (epoch %d done)", path, payload["epoch"])
        return payload
    return None


def rng_state(generator: torch.Generator) -> dict:
    state: dict[str, torch.Tensor | list[torch.Tensor]] = {
        "torch": torch.get_rng_state(),
        "generator": generator.get_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict, generator: torch.Generator) -> None:
    torch.set_rng_state(state["torch"])
    generator.set_state(state["generator"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
