"""Atomic artefact writing, content digests and failure records.

Every artefact is written under a temporary name beside its target and renamed
into place, so a killed job never leaves a half-written file under the final
name. A shape that cannot be processed gets a *failure record* at the artefact's
path instead (the same file type, marked as failed, with the message), so the
workflow's DAG stays static, later stages skip the shape, and the status tables
say why.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

__all__ = [
    "FAILED_KEY",
    "ShapeFailed",
    "array_digest",
    "atomic_path",
    "write_json",
    "write_store_failure",
]

#: Key of the failure message inside a failure record.
FAILED_KEY = "__failed__"


class ShapeFailed(Exception):
    """An upstream stage recorded this shape as failed; carry its message on.

    Parameters
    ----------
    path : str
        The failure record that was read.
    message : str
        The original one-line problem (``file: problem``).
    """

    def __init__(self, path: str | os.PathLike, message: str):
        self.path = os.fspath(path)
        self.message = message
        super().__init__(message)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, *, directory: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    Parameters
    ----------
    target : path
        Final file or folder name. Its parent is created.
    directory : bool
        Whether the artefact is a folder (a Zarr store, a dataset tree).

    Notes
    -----
    The temporary name keeps the target's suffix (``.tmp-XXXX.npz``) so that
    writers which dispatch on the suffix behave. On error the temporary is
    removed and the target left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    suffix = "".join(target.suffixes[-1:])
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.stem}.tmp-", suffix=suffix, dir=target.parent))
    if not directory:
        tmp.rmdir()
    try:
        yield tmp
        if directory and target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp) if tmp.is_dir() else tmp.unlink()


def write_json(target: str | os.PathLike, payload: object) -> None:
    """Write JSON atomically, with sorted keys so equal content gives equal bytes."""
    with atomic_path(target) as tmp:
        tmp.write_text(json.dumps(payload, indent=2, sort_keys=True, allow_nan=False) + "\n")


def array_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over names, dtypes, shapes and bytes of arrays, in key order.

    Used to detect truncated or altered artefacts on read.
    """
    digest = hashlib.sha256()
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def write_store_failure(path: str | os.PathLike, message: str) -> Path:
    """Record at ``path`` (a Zarr store artefact) that the shape failed, and why.

    The record is an empty Zarr group whose attributes hold the one-line message
    under :data:`FAILED_KEY`; the stores' readers raise :class:`ShapeFailed` on it.
    """
    import zarr

    from partsym import __version__

    with atomic_path(path, directory=True) as tmp:
        root = zarr.open_group(str(tmp), mode="w")
        root.attrs.update({FAILED_KEY: str(message), "partsym_version": __version__})
    return Path(path)
