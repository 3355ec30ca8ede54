"""The shipped encoders: provenance, loading by name, and `partsym detect` with them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from partsym.nn.weights import load_encoder, shipped_weights_path

NAMES = ("pretrained-symcl", "pretrained-symml")


@pytest.mark.parametrize("name", NAMES)
def test_shipped_weights_load_with_provenance(name):
    path = shipped_weights_path(name)
    model = load_encoder(name)
    provenance = json.loads(path.with_suffix(".json").read_text())
    assert provenance["method"] == name.split("-")[1]
    assert provenance["fingerprint"] and provenance["git_commit"]
    assert {"seed", "encoder", provenance["method"]} <= set(provenance["config"])  # the train config
    assert path.with_name(f"{name}.train_log.csv").stat().st_size > 0
    z = load_encoder(name)(_random_patches(4))
    assert z.shape == (4, model.config.out_dim) and bool(np.isfinite(z.detach().numpy()).all())


def _random_patches(n: int):
    import torch

    generator = torch.Generator().manual_seed(0)
    return torch.rand((n, 512, 3), generator=generator, dtype=torch.float32)


def _detect(shape, out, *extra: str) -> dict:
    result = subprocess.run(
        [sys.executable, "-m", "partsym.cli", "-q", "detect", str(shape), "-o", str(out),
         "--points", "4096", "--centres", "64", "--sizes", "256", "512", *extra],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((out / "symmetries.json").read_text())


def test_detect_with_shipped_weights_on_a_generated_chair(tmp_path):
    from partsym.datasets import synthetic
    from partsym.detect.recall import group_recall
    from partsym.icp.align import DELTA_SIM, icp_distance
    from partsym.io import load_any

    spec = synthetic.plan(categories=("Chair",), per_category=1, seed=5)[0]
    directory = synthetic.write_shape(synthetic.generate_shape(spec), tmp_path / "data")
    record = _detect(directory, tmp_path / "out")
    assert record["model"]["name"] == "pretrained-symcl"
    cloud = trimesh.load(tmp_path / "out" / "cloud.ply", process=False)
    points = np.asarray(cloud.vertices, dtype=np.float64)
    assert record["symmetries"], "no symmetry found on a chair with repeated legs"
    for symmetry in record["symmetries"]:
        regions = [np.asarray(r) for r in symmetry["regions"]]
        assert 2 <= len(regions) <= 30 and symmetry["max_d_icp"] <= DELTA_SIM
        # Its own ICP check, recomputed independently of the pipeline.
        assert icp_distance(points[regions[0]], points[regions[1]]) <= DELTA_SIM + 1e-6
    # The constructed copies (legs, ...) are found: recall of the generator's groups.
    from partsym.annotate.parts import constructed_groups
    from partsym.geometry.cloud import sample_shape

    shape = load_any(directory)
    truth = constructed_groups(directory, list(shape.part_ids))
    part = sample_shape(shape, 4096, 64, seed=0).part
    recall, _ = group_recall([s["regions"] for s in record["symmetries"]], part, truth)
    assert recall > 0.0


def test_detect_with_shipped_weights_on_a_messy_mesh(tmp_path):
    # Several components, an open surface, duplicated faces (non-manifold edges).
    boxes = [
        trimesh.creation.box(extents=(0.2, 0.6, 0.2), transform=trimesh.transformations.translation_matrix(t))
        for t in [(-0.5, 0, 0), (0.5, 0, 0), (0, 0, 0.5)]
    ]  # fmt: skip
    cylinder = trimesh.creation.cylinder(radius=0.15, height=0.8)
    cylinder.faces = cylinder.faces[: len(cylinder.faces) * 3 // 4]  # open it
    mesh = trimesh.util.concatenate([*boxes, cylinder])
    mesh = trimesh.Trimesh(mesh.vertices, np.vstack([mesh.faces, mesh.faces[:10]]), process=False)
    path = tmp_path / "messy.ply"
    mesh.export(path)
    record = _detect(path, tmp_path / "out", "--model", "pretrained-symml")
    for symmetry in record["symmetries"]:
        assert symmetry["max_d_icp"] <= 0.005
    assert (tmp_path / "out" / "preview.png").stat().st_size > 0
