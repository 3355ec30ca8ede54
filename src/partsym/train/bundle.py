"""Training bundles: everything SymCL and SymML train on, in one portable ``.npz`` file.

A GPU machine lent for a few minutes has PyTorch but not the geometry stack
(Open3D, pymeshlab, Zarr) that makes the training data, so the data is made here
by the workflow and carried there as a bundle (``scripts/gpu_train.py``):

* ``views``: the SymCL view sets by store name, every field of
  :class:`~partsym.train.views.ViewSet` (the views optionally as float16, which
  halves the file; the rounding, 2^-11 of the unit ball, is far below the
  patches' sampling noise, and the data fingerprint is that of the rounded views);
* ``train`` and ``validation``: :class:`~partsym.train.data.IcpShape` lists
  (patches, d_ICP matrix);
* ``meta``: a JSON-able dict (the config, its cache keys, the view dtype).

:func:`write_bundle` writes one atomically, :func:`read_bundle` reads it back into
the objects :func:`~partsym.train.loop.train_symcl` and
:func:`~partsym.train.loop.train_symml` take.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from partsym.errors import InputError
from partsym.io.store import atomic_path
from partsym.train.data import IcpShape
from partsym.train.views import ViewSet

#: Format version of a bundle's ``meta``; a reader refuses other versions.
BUNDLE_VERSION = 1
#: ViewSet fields stored per view set, besides ``params``.
_VIEW_FIELDS = ("views", "size", "centre", "view_centre", "scale", "reflect_axis", "count")


@dataclass
class TrainingBundle:
    """The contents of a bundle.

    Attributes
    ----------
    views : dict of str to ViewSet
        SymCL view sets by store name; ``views`` as float32.
    train, validation : list of IcpShape
    meta : dict
        What the writer passed, plus ``version`` and ``view_dtype``.
    """

    views: dict[str, ViewSet]
    train: list[IcpShape]
    validation: list[IcpShape]
    meta: dict[str, Any] = field(default_factory=dict)


def write_bundle(
    path: str | os.PathLike,
    views: Mapping[str, ViewSet],
    train: Sequence[IcpShape],
    validation: Sequence[IcpShape],
    meta: Mapping[str, Any] | None = None,
    *,
    view_dtype: str = "float16",
) -> Path:
    """Write a training bundle (uncompressed ``.npz``), atomically.

    Parameters
    ----------
    path : path
        Target file; replaced if present.
    views : mapping of str to ViewSet
        View sets by name (:func:`partsym.io.artefacts.read_view_stores`).
    train, validation : sequence of IcpShape
    meta : mapping, optional
        JSON-serialisable provenance (config, keys, ...).
    view_dtype : {"float16", "float32"}

    Returns
    -------
    Path
    """
    if view_dtype not in ("float16", "float32"):
        raise ValueError(f"view_dtype must be float16 or float32, got {view_dtype!r}")
    arrays: dict[str, np.ndarray] = {}
    names, view_params = [], []
    for index, (name, view_set) in enumerate(views.items()):
        names.append(name)
        view_params.append(view_set.params)
        for key in _VIEW_FIELDS:
            value = np.asarray(getattr(view_set, key))
            arrays[f"view{index}_{key}"] = value.astype(view_dtype) if key == "views" else value
    sids = {}
    for group, shapes in (("train", train), ("validation", validation)):
        sids[group] = [shape.sid for shape in shapes]
        for index, shape in enumerate(shapes):
            arrays[f"{group}{index}_patches"] = shape.patches
            arrays[f"{group}{index}_matrix"] = shape.matrix
    header = {
        **dict(meta or {}),
        "version": BUNDLE_VERSION,
        "view_dtype": view_dtype,
        "view_names": names,
        "view_params": view_params,
        "sids": sids,
    }
    arrays["meta"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, **arrays)  # type: ignore[arg-type]  # numpy types **kwds as allow_pickle
    return Path(path)


def read_bundle(path: str | os.PathLike) -> TrainingBundle:
    """Read a bundle written by :func:`write_bundle`.

    Raises
    ------
    InputError
        Missing, not a bundle, another format version, or an inconsistent field.
    """
    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(path, "no such training bundle") from None
    except (ValueError, OSError, EOFError) as error:
        raise InputError(path, f"not a training bundle ({type(error).__name__})") from None
    with data:
        if "meta" not in data.files:
            raise InputError(path, "not a training bundle (no meta entry)")
        try:
            meta = json.loads(data["meta"].tobytes().decode())
        except ValueError:
            raise InputError(path, "training bundle's meta is not JSON") from None
        if meta.get("version") != BUNDLE_VERSION:
            raise InputError(
                path, f"training bundle version {meta.get('version')}, expected {BUNDLE_VERSION}"
            )
        try:
            views = {}
            for index, (name, params) in enumerate(
                zip(meta["view_names"], meta["view_params"], strict=True)
            ):
                fields = {key: data[f"view{index}_{key}"] for key in _VIEW_FIELDS}
                fields["views"] = fields["views"].astype(np.float32)
                views[name] = ViewSet(**fields, params=params)
            groups = {
                group: [
                    IcpShape(sid, data[f"{group}{i}_patches"], data[f"{group}{i}_matrix"])
                    for i, sid in enumerate(meta["sids"][group])
                ]
                for group in ("train", "validation")
            }
        except KeyError as error:
            raise InputError(path, f"training bundle lacks {error}") from None
    return TrainingBundle(views, groups["train"], groups["validation"], meta)
