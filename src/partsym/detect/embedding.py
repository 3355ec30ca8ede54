"""Batched embedding of every patch of a cloud (the ``embed`` stage).

A :class:`~partsym.geometry.patches.PatchSet` holds, per size ``s``, ``(C, 512)``
cloud indices. The detection pipeline embeds all ``C * S`` patches in one stream, in
*size-major* order: rows ``0 .. C-1`` are the centres at the smallest size, the
next ``C`` rows the next size, and so on (:func:`patch_rows` says which size and
centre a row is; :func:`gather_patches` gives the ``(C * S, 512, 3)`` points). The
embedder is anything that maps ``(n, N, 3)`` float patches to ``(n, d)`` features:
a :class:`~partsym.nn.encoder.PatchEncoder`, the hand-crafted
:func:`partsym.geometry.descriptors.describe` baseline, or any callable;
:func:`resolve_embedder` turns a model argument (shipped weights name, encoder
file, ``"descriptor"``, encoder, callable) into an :class:`Embedder` and
:func:`embed_patches` runs it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from partsym.errors import InputError
from partsym.geometry.patches import PatchSet

#: Model name that selects the hand-crafted descriptor baseline.
DESCRIPTOR = "descriptor"


Features = Callable[[np.ndarray], np.ndarray]


@dataclass
class Embedder:
    """A patch feature function plus what to record about it.

    Attributes
    ----------
    features : callable
        ``(n, N, 3) float32 -> (n, d)``; called on batches.
    name : str
        ``"pretrained-symcl"``, a file path, ``"descriptor"``, or a callable's name.
    info : dict
        JSON-serialisable provenance (source file, training extra, ...).
    """

    features: Features
    name: str
    info: dict[str, Any] = field(default_factory=dict)


def resolve_embedder(model: Any, *, batch_size: int = 256) -> Embedder:
    """Turn a model argument into an :class:`Embedder`.

    Parameters
    ----------
    model : str, os.PathLike, PatchEncoder, Embedder or callable
        ``"descriptor"``: ``partsym.descriptors.describe``; another string or path:
        an encoder file or the name of shipped weights (``"pretrained-symcl"``,
        ``"pretrained-symml"``, see :func:`partsym.nn.encoder.load_encoder`); a
        ``PatchEncoder`` instance; or any callable ``(n, N, 3) -> (n, d)``.
    batch_size : int
        Patches per encoder forward pass.

    Raises
    ------
    InputError
        Missing or unreadable encoder file / weights.
    """
    if isinstance(model, Embedder):
        return model
    if isinstance(model, str | os.PathLike) and os.fspath(model) == DESCRIPTOR:
        # written by another module; imported lazily so detection works without it
        try:
            from partsym.geometry.descriptors import describe
        except ImportError:
            raise InputError(
                None, "the descriptor baseline (partsym.descriptors.describe) is not installed"
            ) from None

        return Embedder(describe, DESCRIPTOR, {"kind": "descriptor"})
    if isinstance(model, str | os.PathLike):
        from partsym.nn.weights import load_encoder

        encoder = load_encoder(model)
        info: dict[str, Any] = {
            "kind": "encoder",
            "source": str(encoder.provenance.get("source", model)),
        }
        info["config"] = encoder.config.to_dict()
        return Embedder(_encoder_features(encoder, batch_size), os.fspath(model), info)
    try:
        from partsym.nn.descriptor_head import DescriptorHead
        from partsym.nn.encoder import PatchEncoder
    except ImportError:  # pragma: no cover - torch is a hard dependency
        # Stand-ins that isinstance matches with nothing (empty tuples of classes);
        # mypy does not allow rebinding a class name to them.
        PatchEncoder = DescriptorHead = ()  # type: ignore[assignment,misc]
    if isinstance(model, (PatchEncoder, DescriptorHead)):
        info = {"kind": "encoder", "source": None, "config": model.config.to_dict()}
        source = getattr(model, "provenance", {}).get("source")
        if source:
            info["source"] = str(source)
        return Embedder(_encoder_features(model, batch_size), str(source or "<encoder>"), info)
    if callable(model):
        name = getattr(model, "__qualname__", type(model).__name__)
        return Embedder(model, str(name), {"kind": "callable"})
    raise InputError(
        None, f"model must be a name, a path or a callable, got {type(model).__name__}"
    )


def _encoder_features(encoder, batch_size: int) -> Features:
    from partsym.nn.encoder import embed

    def features(patches: np.ndarray) -> np.ndarray:
        return embed(patches, encoder, batch_size=batch_size)

    return features


def patch_rows(patches: PatchSet) -> tuple[np.ndarray, np.ndarray]:
    """Size and centre position of every row of :func:`gather_patches`.

    Returns
    -------
    size : (C * S,) int64
        Patch size ``s`` of each row.
    centre_position : (C * S,) int64
        Position in ``patches.centres`` of each row's centre.
    """
    n_centres = len(patches.centres)
    size = np.repeat(np.asarray(patches.sizes, dtype=np.int64), n_centres)
    centre_position = np.tile(np.arange(n_centres, dtype=np.int64), len(patches.sizes))
    return size, centre_position


def gather_patches(points: np.ndarray, patches: PatchSet) -> np.ndarray:
    """Coordinates of every patch, size-major.

    Parameters
    ----------
    points : (n, 3) float
        The cloud the patch indices refer to.
    patches : PatchSet

    Returns
    -------
    (C * S, n_fps, 3) float32
    """
    points = np.asarray(points, dtype=np.float32)
    if len(points) != patches.n_points:
        raise InputError(
            None, f"patches refer to a {patches.n_points}-point cloud, got {len(points)} points"
        )
    index = np.concatenate([patches.index[s] for s in patches.sizes])
    return points[index]


def embed_patches(
    points: np.ndarray,
    patches: PatchSet,
    model: Any,
    *,
    batch_size: int = 256,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Embed all ``C * S`` patches of a cloud, in batches.

    Parameters
    ----------
    points : (n, 3) float
    patches : PatchSet
    model : see :func:`resolve_embedder`
    batch_size : int
        Patches handed to the feature function at a time (bounds memory).
    progress : callable(int), optional
        Called with the number of patches finished after each batch.

    Returns
    -------
    (C * S, d) float32
        Rows in the order of :func:`patch_rows`.
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    embedder = resolve_embedder(model, batch_size=batch_size)
    coordinates = gather_patches(points, patches)
    blocks = []
    for start in range(0, len(coordinates), batch_size):
        block = np.asarray(embedder.features(coordinates[start : start + batch_size]))
        if block.ndim != 2 or len(block) != len(coordinates[start : start + batch_size]):
            raise ValueError(f"{embedder.name} returned features of shape {block.shape}")
        blocks.append(block.astype(np.float32, copy=False))
        if progress is not None:
            progress(len(block))
    if not blocks:
        return np.zeros((0, 0), dtype=np.float32)
    features = np.concatenate(blocks)
    if not np.isfinite(features).all():
        raise InputError(None, f"{embedder.name} produced non-finite features")
    return features
