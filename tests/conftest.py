"""Shared fixtures: small meshes written to disk."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh


@pytest.fixture
def box_obj(tmp_path: Path) -> Path:
    """A 2 x 1 x 0.5 box as OBJ."""
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(2.0, 1.0, 0.5)).export(path)
    return path


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
