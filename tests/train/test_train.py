"""partsym.train: losses against direct evaluations, metrics against scipy/sklearn,
seeded determinism, interrupt + resume, damaged checkpoints, the training log."""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np
import pytest
import torch
from scipy.stats import spearmanr

from partsym.nn.encoder import embed
from partsym.nn.weights import load_encoder
from partsym.train.data import IcpShape
from partsym.train.loop import (
    learning_rate,
    read_train_log,
    save_untrained_encoder,
    train_symcl,
    train_symml,
    untrained_encoder,
)
from partsym.train.losses import LATENT_EPS, TARGET_EPS, log_ratio_loss, nt_xent_loss
from partsym.train.metrics import average_precision, pooled_retrieval_metrics, retrieval_metrics
from partsym.train.views import ViewSet

POINTS = 32  # points per tiny patch: keeps every training run well under a second per epoch

# Small tensors: torch on one thread for the whole module (the conftest fixture).
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))  # an orthogonal matrix, reflections included


def _tiny_problem(seed: int = 0, n_base: int = 12, pairs_per_base: int = 1, noise: float = 0.15):
    """Views = random orthogonal maps + anisotropic scaling of a few random clouds."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(n_base, POINTS, 3)).astype(np.float32)
    views = np.stack(
        [
            [
                (cloud + rng.normal(scale=noise, size=cloud.shape))
                @ _rotation(rng)
                * rng.uniform(0.7, 1.3, 3)
                for _ in range(2)
            ]
            for cloud in base
            for _ in range(pairs_per_base)
        ]
    ).astype(np.float32)
    view_set = ViewSet(
        views=views,
        size=np.full(len(views), POINTS, np.int32),
        centre=np.arange(len(views)),
        view_centre=np.zeros((len(views), 2), np.int64),
        scale=np.ones((len(views), 2, 3), np.float32),
        reflect_axis=np.full((len(views), 2), -1, np.int8),
        count=np.full((len(views), 2), POINTS, np.int32),
    )
    # An "ICP shape": every base cloud twice (a copy under an orthogonal map), with a
    # d_ICP that is tiny for copies and grows with the base index difference.
    patches = np.concatenate([base, np.stack([c @ _rotation(rng) for c in base])])
    label = np.arange(2 * n_base) % n_base
    matrix = 0.01 * np.abs(label[:, None] - label[None, :]) + 0.02 * (label[:, None] != label[None])
    matrix = matrix + 0.001 * (1 - np.eye(2 * n_base))
    return view_set, IcpShape("tiny", patches, matrix)


def _ellipsoids(seed: int = 0) -> IcpShape:
    """Patches of a two-parameter family (ellipsoids with axes 1, a, b), with a
    target distance that grows with the difference of the log axis ratios."""
    rng = np.random.default_rng(seed)
    axes = np.array([(1.0, a, b) for a in (0.3, 0.55, 1.0) for b in (0.3, 0.55, 1.0, 1.5)])
    sphere = rng.normal(size=(len(axes), POINTS, 3))
    sphere /= np.linalg.norm(sphere, axis=-1, keepdims=True)
    patches = np.stack([(p * axis) @ _rotation(rng) for p, axis in zip(sphere, axes, strict=True)])
    logs = np.log(axes[:, 1:])
    matrix = 0.005 + 0.05 * np.abs(logs[:, None] - logs[None]).sum(-1)
    np.fill_diagonal(matrix, 0.0)
    return IcpShape("ellipsoids", patches, matrix)


def _params(**symcl) -> dict:
    return {
        "device": "cpu",
        "seed": 3,
        "encoder": "fast",
        "checkpoint_every": 1,
        "symcl": {
            "epochs": 4,
            "batch_size": 6,
            "lr": 0.003,
            "weight_decay": 1e-4,
            "temperature": 0.1,
            "warmup_epochs": 1,
        }
        | symcl,
        "symml": {
            "init": "symcl",
            "epochs": 4,
            "batch_patches": 6,
            "batches_per_shape": 3,
            "lr": 0.002,
            "weight_decay": 1e-4,
            "warmup_epochs": 1,
        },
    }


def _state(path) -> dict[str, torch.Tensor]:
    return load_encoder(path).state_dict()


def _assert_identical(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


# ------------------------------------------------------------------------ losses
def test_nt_xent_matches_hand_computation():
    rng = np.random.default_rng(0)
    z1, z2 = rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
    tau = 0.5
    z = np.concatenate([z1, z2])
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    sim = z @ z.T
    losses = []
    for i in range(6):
        partner = (i + 3) % 6
        denominator = sum(math.exp(sim[i, k] / tau) for k in range(6) if k != i)
        losses.append(-math.log(math.exp(sim[i, partner] / tau) / denominator))
    got = nt_xent_loss(torch.tensor(z1), torch.tensor(z2), tau)
    assert float(got) == pytest.approx(np.mean(losses), rel=1e-12)


def test_nt_xent_two_pairs_closed_form():
    # Orthogonal unit vectors, identical views: s_ip = 1, the two negatives 0.
    z1 = torch.tensor([[1.0, 0.0], [0.0, 1.0]], dtype=torch.float64)
    tau = 0.2
    expected = -math.log(math.exp(1 / tau) / (math.exp(1 / tau) + 2 * math.exp(0)))
    assert float(nt_xent_loss(z1, z1.clone(), tau)) == pytest.approx(expected, rel=1e-12)


def test_log_ratio_loss_matches_equation_8():
    rng = np.random.default_rng(1)
    m = 5
    z = rng.normal(size=(m, 8))
    target = rng.uniform(0.0, 0.05, size=(m, m))
    target = (target + target.T) / 2
    np.fill_diagonal(target, 0.0)
    unit = z / np.linalg.norm(z, axis=1, keepdims=True)
    latent = 1 - unit @ unit.T
    terms = []
    for a, i, j in itertools.permutations(range(m), 3):
        lhs = math.log((latent[a, i] + LATENT_EPS) / (latent[a, j] + LATENT_EPS))
        rhs = math.log((target[a, i] + TARGET_EPS) / (target[a, j] + TARGET_EPS))
        terms.append((lhs - rhs) ** 2)
    got = log_ratio_loss(torch.tensor(z), torch.tensor(target))
    # Ordered triplets count each unordered (i, j) twice with the same value: same mean.
    assert float(got) == pytest.approx(np.mean(terms), rel=1e-10)


def test_log_ratio_loss_is_zero_for_proportional_distances():
    rng = np.random.default_rng(2)
    z = torch.tensor(rng.normal(size=(6, 4)))
    unit = torch.nn.functional.normalize(z, dim=-1)
    latent = (1 - unit @ unit.T).clamp_min(0)
    # target + e_d = 3 (latent + e_z): every log ratio agrees.
    target = 3 * (latent + LATENT_EPS) - TARGET_EPS
    assert float(log_ratio_loss(z, target)) == pytest.approx(0.0, abs=1e-18)


# ----------------------------------------------------------------------- metrics
def test_retrieval_metrics_match_scipy_and_sklearn():
    metrics_module = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(4)
    n = 14
    embeddings = rng.normal(size=(n, 5))
    matrix = rng.uniform(0, 0.02, size=(n, n))
    matrix = (matrix + matrix.T) / 2
    got = retrieval_metrics(embeddings, matrix, delta=0.006)
    unit = embeddings / np.linalg.norm(embeddings, axis=1, keepdims=True)
    upper = np.triu_indices(n, 1)
    latent, target = (1 - unit @ unit.T)[upper], matrix[upper]
    assert got["spearman"] == pytest.approx(spearmanr(latent, target).statistic, abs=1e-12)
    expected_auc = metrics_module.roc_auc_score(target <= 0.006, -latent)
    assert got["auroc"] == pytest.approx(expected_auc, abs=1e-12)


def test_retrieval_metrics_ties_and_empty_class():
    sk = pytest.importorskip("sklearn.metrics")
    embeddings = np.array([[1.0, 0], [1.0, 0], [0, 1.0], [0, 1.0], [1.0, 1.0]])
    matrix = np.full((5, 5), 0.1)
    matrix[0, 1] = matrix[1, 0] = matrix[2, 3] = matrix[3, 2] = 0.001
    got = retrieval_metrics(embeddings, matrix)
    unit = embeddings / np.linalg.norm(embeddings, axis=1, keepdims=True)
    upper = np.triu_indices(5, 1)
    latent = (1 - unit @ unit.T)[upper]
    assert got["auroc"] == pytest.approx(sk.roc_auc_score(matrix[upper] <= 0.005, -latent))
    assert got["auroc"] == pytest.approx(1.0)
    none_symmetric = retrieval_metrics(embeddings, np.full((5, 5), 0.1) + np.eye(5))
    assert math.isnan(none_symmetric["auroc"])


def test_learning_rate_schedule():
    assert learning_rate(0, 100, 10, 1.0) == pytest.approx(0.1)
    assert learning_rate(9, 100, 10, 1.0) == pytest.approx(1.0)
    assert learning_rate(10, 100, 10, 1.0) == pytest.approx(1.0)
    assert learning_rate(55, 100, 10, 1.0) == pytest.approx(0.5)
    assert learning_rate(100, 100, 10, 1.0) == pytest.approx(0.0, abs=1e-15)
    assert learning_rate(0, 10, 0, 2.0) == pytest.approx(2.0)


# ---------------------------------------------------------------------- training
def test_symcl_trains_logs_and_is_deterministic(tmp_path):
    views, shape = _tiny_problem()
    params = _params(epochs=8)
    path = train_symcl([views], tmp_path / "a", params=params, validation=[shape], progress=False)
    assert path == tmp_path / "a" / "encoder.pt"
    frame = read_train_log(tmp_path / "a" / "train_log.parquet")
    assert list(frame.columns) == ["step", "epoch", "loss", "lr", "val_spearman", "val_auroc", "val_map"]
    steps_per_epoch = 2  # 12 pairs / 6
    assert len(frame) == 8 * steps_per_epoch and frame["step"].tolist() == list(range(16))
    per_epoch = frame.groupby("epoch")["loss"].mean()
    assert per_epoch.iloc[-2:].mean() < 0.7 * per_epoch.iloc[:2].mean()
    epoch_ends = frame.groupby("epoch").tail(1)
    assert epoch_ends["val_auroc"].notna().all() and frame["val_auroc"].notna().sum() == 8
    assert epoch_ends["val_map"].between(0, 1).all() and frame["val_map"].notna().sum() == 8
    meta = frame.attrs["partsym"]
    assert meta["method"] == "symcl" and meta["params"] == params and len(meta["fingerprint"]) == 64
    extra = load_encoder(path).provenance["extra"]
    assert extra["validation"]["auroc"] == pytest.approx(epoch_ends["val_auroc"].iloc[-1])
    assert extra["validation"]["map"] == pytest.approx(epoch_ends["val_map"].iloc[-1])
    assert extra["epochs"] == 8 and extra["fingerprint"] == meta["fingerprint"]
    # The curve's start: the same validation of the model before its first step.
    start = retrieval_metrics(embed(shape.patches, untrained_encoder(params)), shape.matrix)
    assert set(extra["validation_start"]) == {"spearman", "auroc", "map"}
    expected = {k: start[k] for k in ("spearman", "auroc", "map")}
    assert extra["validation_start"] == pytest.approx(expected)
    # Same inputs and seed: identical weights; another seed: different ones.
    train_symcl([views], tmp_path / "b", params=params, validation=[shape], progress=False)
    _assert_identical(_state(path), _state(tmp_path / "b" / "encoder.pt"))
    other = train_symcl([views], tmp_path / "c", params=params | {"seed": 4}, progress=False)
    assert not torch.equal(_state(path)["head.0.weight"], _state(other)["head.0.weight"])


class _Interrupt(Exception):
    pass


def _stop_after(epochs: int):
    def callback(done: int, _metrics: dict) -> None:
        if done == epochs:
            raise _Interrupt

    return callback


def test_interrupted_symcl_resumes_bit_identically(tmp_path, caplog):
    views, shape = _tiny_problem()
    params = _params(epochs=4)
    reference = train_symcl([views], tmp_path / "ref", params=params, validation=[shape],
                            progress=False)  # fmt: skip
    with pytest.raises(_Interrupt):
        train_symcl([views], tmp_path / "run", params=params, validation=[shape], progress=False,
                    on_epoch_end=_stop_after(2))  # fmt: skip
    assert not (tmp_path / "run" / "encoder.pt").exists()
    with caplog.at_level(logging.INFO, logger="partsym.train"):
        resumed = train_symcl([views], tmp_path / "run", params=params, validation=[shape],
                              progress=False)  # fmt: skip
    assert "resuming from" in caplog.text and "epoch 2 done" in caplog.text
    _assert_identical(_state(reference), _state(resumed))
    ref_log = read_train_log(tmp_path / "ref" / "train_log.parquet")
    run_log = read_train_log(tmp_path / "run" / "train_log.parquet")
    assert ref_log.equals(run_log)
    # the validation before training survives the interruption
    start = load_encoder(reference).provenance["extra"]["validation_start"]
    assert start["auroc"] is not None
    assert load_encoder(resumed).provenance["extra"]["validation_start"] == start


def test_damaged_checkpoint_is_ignored(tmp_path, caplog):
    views, _ = _tiny_problem()
    params = _params(epochs=4)
    reference = train_symcl([views], tmp_path / "ref", params=params, progress=False)
    with pytest.raises(_Interrupt):
        train_symcl(
            [views], tmp_path / "run", params=params, progress=False, on_epoch_end=_stop_after(3)
        )
    checkpoints = sorted((tmp_path / "run" / "checkpoints").glob("epoch-*.pt"))
    assert [p.name for p in checkpoints] == ["epoch-00002.pt", "epoch-00003.pt"]
    data = bytearray(checkpoints[-1].read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte in the middle of the newest
    checkpoints[-1].write_bytes(bytes(data))
    with caplog.at_level(logging.INFO, logger="partsym.train"):
        resumed = train_symcl([views], tmp_path / "run", params=params, progress=False)
    assert "ignoring checkpoint" in caplog.text and "checksum" in caplog.text
    assert "epoch 2 done" in caplog.text
    _assert_identical(_state(reference), _state(resumed))
    # Every checkpoint unreadable (truncated): start over, same result.
    for path in (tmp_path / "run" / "checkpoints").glob("epoch-*.pt"):
        path.write_bytes(path.read_bytes()[:100])
    (tmp_path / "run" / "encoder.pt").unlink()
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="partsym.train"):
        again = train_symcl([views], tmp_path / "run", params=params, progress=False)
    assert "training from the start" in caplog.text
    _assert_identical(_state(reference), _state(again))


def test_symml_from_symcl_lowers_loss_and_resumes(tmp_path):
    views, shape = _tiny_problem()
    params = _params(epochs=2)
    symcl = train_symcl([views], tmp_path / "cl", params=params, progress=False)
    params["symml"]["epochs"] = 8
    shape = _ellipsoids()
    reference = train_symml(
        [shape], tmp_path / "ml", params=params, init=symcl, validation=[shape], progress=False
    )
    frame = read_train_log(tmp_path / "ml" / "train_log.parquet")
    assert len(frame) == 8 * 3
    per_epoch = frame.groupby("epoch")["loss"].mean()
    assert per_epoch.iloc[-2:].mean() < 0.7 * per_epoch.iloc[:2].mean()
    assert frame.attrs["partsym"]["method"] == "symml"
    with pytest.raises(_Interrupt):
        train_symml(
            [shape],
            tmp_path / "ml2",
            params=params,
            init=symcl,
            validation=[shape],
            progress=False,
            on_epoch_end=_stop_after(5),
        )
    resumed = train_symml(
        [shape], tmp_path / "ml2", params=params, init=symcl, validation=[shape], progress=False
    )
    _assert_identical(_state(reference), _state(resumed))


def test_untrained_encoder_is_seeded_and_saved_with_provenance(tmp_path):
    params = _params()
    a, b = untrained_encoder(params), untrained_encoder(params)
    _assert_identical(a.state_dict(), b.state_dict())
    path = save_untrained_encoder(params, tmp_path / "untrained" / "encoder.pt")
    loaded = load_encoder(path)
    _assert_identical(a.state_dict(), loaded.state_dict())
    assert loaded.provenance["extra"]["method"] == "untrained"
    assert loaded.provenance["extra"]["params"] == {"seed": 3, "encoder": "fast"}


def test_bad_inputs_are_reported():
    from partsym.errors import InputError

    with pytest.raises(InputError):
        IcpShape("x", np.zeros((2, 8, 3)), np.zeros((2, 2)))
    with pytest.raises(InputError):
        IcpShape("x", np.zeros((4, 8, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError):
        retrieval_metrics(np.zeros((4, 2)), np.zeros((3, 3)))
    with pytest.raises(InputError):
        train_symml([], "/nonexistent", params=_params(), progress=False)


# ---------------------------------------------------------------------- workflow
TINY_RUN = {
    "run": "tinytrain",
    "dataset": {
        "kind": "synthetic",
        "categories": ["Chair", "Table"],
        "per_category": 3,
        "seed": 3,
    },
    "sample": {"points": 1024, "centres": 16},
    "patches": {"sizes": [128], "points_per_patch": 64},
    "views": {"counts": [4]},
    "icp": {"patches": 5, "size": 128, "restarts": 8, "max_iter": 20},
    "train": {
        "checkpoint_every": 1,
        "symcl": {"epochs": 2, "batch_size": 4},
        "symml": {"epochs": 2, "batch_patches": 4, "batches_per_shape": 1},
    },
}


@pytest.mark.slow
def test_workflow_trains_all_three_models(tmp_path, snakemake_command):
    """A real Snakemake run of the train rules on a tiny config, through the shims."""
    import subprocess

    import yaml

    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(TINY_RUN))
    # SymML trains from scratch by default (train.symml.init), beside SymCL
    command = snakemake_command(tmp_path, "train_symcl", "train_symml", "untrained_model",
                                configfile=tmp_path / "overlay.yaml")  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-4000:]
    models = tmp_path / "results" / "cache" / "models"
    for method in ("symcl", "symml", "untrained"):
        (encoder,) = models.glob(f"{method}/*/encoder.pt")
        assert load_encoder(encoder).provenance["extra"]["method"] == method
    for method in ("symcl", "symml"):
        (log_path,) = models.glob(f"{method}/*/train_log.parquet")
        frame = read_train_log(log_path)
        assert frame["epoch"].max() == 1 and frame["loss"].notna().all()
        assert (log_path.parent / "checkpoints").is_dir()
    (symml,) = models.glob("symml/*/encoder.pt")
    assert load_encoder(symml).provenance["extra"]["params"]["symml"]["epochs"] == 2


def test_failed_upstream_shapes_are_skipped(tmp_path, caplog):
    from partsym.errors import InputError
    from partsym.io.artefacts import load_icp_shapes, read_view_stores
    from partsym.io.store import write_store_failure

    failed = write_store_failure(tmp_path / "views" / "bad.zarr", "bad.obj: no faces")
    failed_icp = write_store_failure(tmp_path / "icp" / "bad.zarr", "bad.obj: no faces")
    views, _ = _tiny_problem()
    params = _params(epochs=1)
    with caplog.at_level(logging.WARNING, logger="partsym"):
        readable = read_view_stores([failed])
        assert readable == {}
        train_symcl({"good": views} | readable, tmp_path / "cl", params=params, progress=False)
        assert load_icp_shapes([(tmp_path / "c.npz", tmp_path / "p.zarr", failed_icp)]) == []
    assert caplog.text.count("upstream stage failed: bad.obj: no faces") == 2
    with pytest.raises(InputError, match="no usable SymCL view pairs"):
        train_symcl(read_view_stores([failed]), tmp_path / "cl2", params=params, progress=False)


def test_average_precision_matches_sklearn_with_ties():
    sk = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(7)
    for trial in range(20):
        scores = rng.integers(0, 6, size=25).astype(float)  # many ties
        relevant = rng.random(25) < 0.3
        if not relevant.any():
            continue
        assert average_precision(scores, relevant) == pytest.approx(
            sk.average_precision_score(relevant, scores), abs=1e-12
        ), trial
    assert math.isnan(average_precision(np.arange(3.0), np.zeros(3, bool)))
    # Perfect ranking: 1; the only relevant item last of 4: precision 1/4.
    assert average_precision(np.array([3.0, 2, 1, 0]), np.array([1, 1, 0, 0], bool)) == 1.0
    assert average_precision(np.array([3.0, 2, 1, 0]), np.array([0, 0, 0, 1], bool)) == 0.25


def test_pooled_retrieval_metrics_rank_pairs_of_all_shapes_together():
    sk = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(8)
    shapes = []
    for n in (6, 9):
        matrix = rng.uniform(0, 0.012, size=(n, n))
        shapes.append((rng.normal(size=(n, 4)), (matrix + matrix.T) / 2))
    pooled = pooled_retrieval_metrics(shapes)
    latent, target, precisions = [], [], []
    for embeddings, matrix in shapes:
        unit = embeddings / np.linalg.norm(embeddings, axis=1, keepdims=True)
        distances = 1 - unit @ unit.T
        upper = np.triu_indices(len(matrix), 1)
        latent.append(distances[upper])
        target.append(matrix[upper])
        for q in range(len(matrix)):
            others = np.arange(len(matrix)) != q
            relevant = matrix[q, others] <= 0.005
            if relevant.any():
                precisions.append(sk.average_precision_score(relevant, -distances[q, others]))
    latent, target = np.concatenate(latent), np.concatenate(target)
    assert pooled["auroc"] == pytest.approx(sk.roc_auc_score(target <= 0.005, -latent), abs=1e-12)
    assert pooled["spearman"] == pytest.approx(spearmanr(latent, target).statistic, abs=1e-12)
    assert pooled["map"] == pytest.approx(np.mean(precisions), abs=1e-12)
    assert pooled["pairs"] == 15 + 36 and pooled["positives"] == int((target <= 0.005).sum())
    # One shape alone is retrieval_metrics.
    assert retrieval_metrics(*shapes[0]) == pooled_retrieval_metrics(shapes[:1])
