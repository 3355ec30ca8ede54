"""The shipped encoders: provenance, loading by name, and `partsym detect` with them."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import trimesh

from partsym.nn.weights import load_encoder, shipped_weights_path

NAMES = ("pretrained-symcl", "pretrained-symml", "pretrained-symcl-vn", "pretrained-symml-vn")


@pytest.mark.parametrize("name", NAMES)
def test_shipped_weights_load_with_provenance(name):
    path = shipped_weights_path(name)
    model = load_encoder(name)
    provenance = json.loads(path.with_suffix(".json").read_text())
    assert provenance["method"] == name.split("-")[1]
    assert re.fullmatch(r"[0-9a-f]{64}", provenance["fingerprint"])
    assert re.fullmatch(r"[0-9a-f]{40}", provenance["git_commit"])
    assert provenance["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()  # these weights
    assert {"seed", "encoder", provenance["method"]} <= set(provenance["config"])  # the train config
    # The training log: every epoch, finite losses, and the validation the provenance quotes.
    log = pd.read_csv(path.with_name(f"{name}.train_log.csv"))
    # val_map was added to the log after these weights were trained: optional here.
    columns = ["step", "epoch", "loss", "lr", "val_spearman", "val_auroc"]
    assert list(log.columns) in (columns, [*columns, "val_map"])
    assert log["step"].tolist() == list(range(len(log)))
    assert sorted(log["epoch"].unique()) == list(range(provenance["epochs"]))
    assert np.isfinite(log["loss"]).all()
    last = log.iloc[-1]
    assert last["val_auroc"] == pytest.approx(provenance["validation"]["auroc"])
    assert last["val_spearman"] == pytest.approx(provenance["validation"]["spearman"])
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


def _check_preview(read_png, path, n_symmetries: int) -> None:
    """The shaded mesh from three 300 x 300 views, one row (under a 26-pixel title
    line) per symmetry, up to 6: region 0 blue-ish, region 1 red-ish (dark where
    detected, light where grown), the rest grey; bounds at 100 pixels a row."""
    preview = read_png(path)
    rows = min(n_symmetries, 6)
    assert preview.size[0] == 3 * 300 + 250 and preview.size[1] >= 326 * rows
    for k in range(rows):
        views = preview.rgb[326 * k : 326 * (k + 1), : 3 * 300].astype(int)
        red, blue = views[..., 0], views[..., 2]
        assert ((blue - red) > 40).sum() > 100 and ((red - blue) > 40).sum() > 100, k
        # shaded grey: neutral, darker than the white background
        neutral = (views.max(axis=-1) - views.min(axis=-1) <= 6) & (views.max(axis=-1) < 230)
        assert neutral.sum() > 100, k


@pytest.mark.slow
def test_detect_on_a_generated_chair(tmp_path, read_png):
    from partsym.datasets import synthetic
    from partsym.detect.recall import group_recall
    from partsym.icp.align import DELTA_SIM, icp_distance
    from partsym.io import load_any

    spec = synthetic.plan(categories=("Chair",), per_category=1, seed=5)[0]
    directory = synthetic.write_shape(synthetic.generate_shape(spec), tmp_path / "data")
    # The product's default model at 8192 points. Measured: the release encoders do
    # not recover the legs here (SymCL at 4096 points, SymML at 4096 and 8192), nor
    # does the descriptor at 4096 (merging then joins leg pairs with seat pieces).
    record = _detect(directory, tmp_path / "out", "--points", "8192")
    assert record["model"]["name"] == "descriptor"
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
    part = sample_shape(shape, 8192, 64, seed=0).part
    recall, recovered = group_recall([s["regions"] for s in record["symmetries"]], part, truth)
    # The four legs (~400 of the 8192 points each) are found. The other constructed
    # groups are thin bars of 48-242 points, under the smallest patch (256 points).
    legs = [g for g in truth if {shape.part_names[p] for p in g} == {"leg"}]
    assert len(legs) == 1 and len(legs[0]) == 4
    assert recovered[truth.index(legs[0])], "the legs are not recovered"
    assert recall >= 1 / len(truth)
    _check_preview(read_png, tmp_path / "out" / "preview.png", len(record["symmetries"]))


@pytest.mark.slow
def test_detect_on_a_messy_mesh(tmp_path, read_png):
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
    # The product's default model at 8192 points and 128 centres. Measured
    # (descriptor): the open cylinder's two halves, then stretches of the cylinder,
    # which slide along it: a likeness, ranked last.
    record = _detect(path, tmp_path / "out", "--points", "8192", "--centres", "128")
    from partsym.icp.align import DELTA_SIM, icp_distance

    assert record["symmetries"], "no symmetry found on a mesh of three equal boxes and a cylinder"
    alike = [s["significance"]["likeness"] for s in record["symmetries"]]
    assert not alike[0] and alike == sorted(alike)  # likenesses after the others
    points = np.asarray(trimesh.load(tmp_path / "out" / "cloud.ply", process=False).vertices)
    for symmetry in record["symmetries"]:
        regions = [np.asarray(r) for r in symmetry["regions"]]
        assert len(regions) >= 2 and symmetry["max_d_icp"] <= DELTA_SIM
        assert icp_distance(points[regions[0]], points[regions[1]]) <= DELTA_SIM + 1e-6
    _check_preview(read_png, tmp_path / "out" / "preview.png", len(record["symmetries"]))
