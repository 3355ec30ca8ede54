"""The encoder's training data, and the fingerprint that identifies it.

:class:`IcpShape` is one shape's SymML supervision: its patches ``(n, N, 3)``
float32 in cloud coordinates and their ``(n, n)`` d_ICP matrix, checked on
construction. :func:`stack_views` stacks the SymCL view pairs of many
:class:`~partsym.train.views.ViewSet` into one ``(P, 2, N, 3)`` array and names each
set ``name:digest``; :func:`data_fingerprint` hashes such entries, in any order,
into the data fingerprint that a training run's checkpoints and encoder file
carry (:func:`file_sha256` adds a file, e.g. the SymCL encoder SymML starts from).
Reading the workflow's stores into these is done by
:func:`partsym.io.artefacts.load_icp_shapes` and
:func:`partsym.io.artefacts.read_view_stores`.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partsym.errors import InputError
from partsym.io.store import array_digest
from partsym.train.views import ViewSet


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


def stack_views(views: Iterable[ViewSet] | Mapping[str, ViewSet]) -> tuple[np.ndarray, list[str]]:
    """All view pairs, stacked: ``(P, 2, N, 3)`` and one ``name:digest`` entry per set.

    Parameters
    ----------
    views : mapping of name to ViewSet, or iterable of ViewSet
        Named sets (the workflow names them after their store) enter the data
        fingerprint under their name, unnamed ones as ``viewset``.
    """
    named = views.items() if isinstance(views, Mapping) else (("viewset", v) for v in views)
    arrays, entries = [], []
    for name, view_set in named:
        stacked = np.ascontiguousarray(view_set.views, dtype=np.float32)
        if stacked.ndim != 4 or stacked.shape[1] != 2 or stacked.shape[-1] != 3:
            raise InputError(None, f"{name}: views must be (V, 2, N, 3), got {stacked.shape}")
        if len(stacked):
            arrays.append(stacked)
            entries.append(f"{name}:{array_digest({'views': stacked})}")
    if not arrays:
        raise InputError(None, "no usable SymCL view pairs (every view store failed or is empty)")
    if len({a.shape[2] for a in arrays}) != 1:
        raise InputError(None, "view stores have different points per view")
    return np.concatenate(arrays), entries


def data_fingerprint(entries: Iterable[str]) -> str:
    """SHA-256 over the sorted data entries (``name:digest``), so order does not matter."""
    digest = hashlib.sha256()
    for entry in sorted(entries):
        digest.update(entry.encode() + b"\n")
    return digest.hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
