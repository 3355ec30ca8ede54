"""partsym.train.bundle (the portable training data) and scripts/gpu_train.py's train step."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from partsym.errors import InputError
from partsym.nn.weights import load_encoder
from partsym.train.bundle import read_bundle, write_bundle
from partsym.train.data import IcpShape
from partsym.train.loop import read_train_log
from partsym.train.views import ViewSet

REPO = Path(__file__).resolve().parents[2]
POINTS = 24


def _view_set(rng: np.random.Generator, n: int) -> ViewSet:
    return ViewSet(
        views=rng.normal(size=(n, 2, POINTS, 3)).astype(np.float32),
        size=np.full(n, 512, np.int32),
        centre=rng.integers(0, 1000, n),
        view_centre=rng.integers(0, 1000, (n, 2)),
        scale=rng.uniform(0.8, 1.2, (n, 2, 3)).astype(np.float32),
        reflect_axis=rng.integers(-1, 3, (n, 2)).astype(np.int8),
        count=np.full((n, 2), 512, np.int32),
        params={"offset": True, "seed": 7},
    )


def _icp_shape(rng: np.random.Generator, sid: str, n: int = 8) -> IcpShape:
    matrix = rng.uniform(0.001, 0.05, (n, n))
    matrix = (matrix + matrix.T) / 2
    np.fill_diagonal(matrix, 0.0)
    return IcpShape(sid, rng.normal(size=(n, POINTS, 3)), matrix)


def _bundle_parts(seed: int = 0):
    rng = np.random.default_rng(seed)
    views = {"chair_0001": _view_set(rng, 10), "gear_0002": _view_set(rng, 6)}
    train = [_icp_shape(rng, "chair_0001"), _icp_shape(rng, "gear_0002")]
    return views, train, [_icp_shape(rng, "chair_0009")]


@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_round_trip(tmp_path, dtype):
    views, train, validation = _bundle_parts()
    path = write_bundle(tmp_path / "b.npz", views, train, validation, {"keys": {"icp": "abc"}},
                        view_dtype=dtype)  # fmt: skip
    bundle = read_bundle(path)
    assert list(bundle.views) == list(views)
    assert bundle.meta["keys"] == {"icp": "abc"} and bundle.meta["view_dtype"] == dtype
    for name, original in views.items():
        back = bundle.views[name]
        assert back.views.dtype == np.float32
        # float16 keeps 11 significant bits: relative error <= 2^-11 (plus subnormals near 0).
        tolerance = 0.0 if dtype == "float32" else 2.0**-11
        np.testing.assert_allclose(back.views, original.views, rtol=tolerance, atol=1e-7)
        for key in ("size", "centre", "view_centre", "scale", "reflect_axis", "count"):
            np.testing.assert_array_equal(getattr(back, key), getattr(original, key))
        assert back.params == original.params
    for group, originals in (("train", train), ("validation", validation)):
        shapes = getattr(bundle, group)
        assert [s.sid for s in shapes] == [s.sid for s in originals]
        for shape, original in zip(shapes, originals, strict=True):
            np.testing.assert_array_equal(shape.patches, original.patches)
            np.testing.assert_array_equal(shape.matrix, original.matrix)


def test_bad_bundles(tmp_path):
    with pytest.raises(InputError, match="no such training bundle"):
        read_bundle(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("not numpy")
    with pytest.raises(InputError, match="not a training bundle"):
        read_bundle(tmp_path / "text.npz")
    np.savez(tmp_path / "plain.npz", x=np.zeros(3))
    with pytest.raises(InputError, match="no meta entry"):
        read_bundle(tmp_path / "plain.npz")
    views, train, validation = _bundle_parts()
    path = write_bundle(tmp_path / "b.npz", views, train, validation)
    with np.load(path) as data:
        arrays = dict(data)
    meta = json.loads(arrays["meta"].tobytes())
    meta["version"] = 99
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(tmp_path / "future.npz", **arrays)
    with pytest.raises(InputError, match="version 99"):
        read_bundle(tmp_path / "future.npz")
    del arrays["view1_scale"]
    arrays["meta"] = np.frombuffer(json.dumps(meta | {"version": 1}).encode(), np.uint8)
    np.savez(tmp_path / "short.npz", **arrays)
    with pytest.raises(InputError, match="lacks"):
        read_bundle(tmp_path / "short.npz")


def test_gpu_train_script_on_cpu(tmp_path):
    """The GPU step as a user runs it, on the CPU with fixed epochs and the fast encoder."""
    views, train, validation = _bundle_parts()
    symcl = {"epochs": 1, "batch_size": 4, "lr": 0.001, "weight_decay": 0.0, "temperature": 0.2,
             "warmup_epochs": 0.25, "pairs_per_epoch": None}  # fmt: skip
    symml = {"init": "symcl", "epochs": 1, "batch_patches": 4, "batches_per_shape": 1,
             "shapes_per_epoch": None, "lr": 0.001, "weight_decay": 0.0, "warmup_epochs": 0.25}  # fmt: skip
    params = {"device": "auto", "seed": 0, "encoder": "paper", "checkpoint_every": 1,
              "symcl": symcl, "symml": symml}  # fmt: skip
    bundle = write_bundle(tmp_path / "b.npz", views, train, validation, {"train_params": params})
    out = tmp_path / "out"
    command = [sys.executable, str(REPO / "scripts" / "gpu_train.py"), "train", str(bundle),
               "--out", str(out), "--device", "cpu", "--encoder", "fast",
               "--symcl-epochs", "2", "--symml-epochs", "1"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    record = json.loads((out / "gpu_train.json").read_text())
    assert record["epochs"] == {"symcl": 2, "symml": 1}
    assert record["device"] == "cpu" and record["encoder"] == "fast"
    assert set(record["step_seconds"]) == {"symcl", "symml"}
    for method, steps in (("symcl", 2 * (16 // 4)), ("symml", 1 * 2)):
        model = load_encoder(out / method / "encoder.pt")
        assert model.provenance["extra"]["method"] == method
        assert model.provenance["extra"]["epochs"] == record["epochs"][method]
        log = read_train_log(out / method / "train_log.parquet")
        assert len(log) == steps and np.isfinite(log["loss"]).all()
    assert "done in" in (out / "gpu_train.log").read_text()
