"""PatchEncoder: invariances, fast == literal, determinism, embed, encoder files.

Invariance tolerances: 1e-8 in float64, 1e-4 in float32 (|z| = 1). Most tests use
a narrow config and 96-point patches to stay fast; one runs the default config on
512-point patches.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import partsym.nn.edgeconv as encoder_module
import partsym.nn.weights as weights_module
from partsym.errors import InputError
from partsym.nn.edgeconv import knn_indices
from partsym.nn.encoder import EncoderConfig, PatchEncoder, embed, normalize_patches
from partsym.nn.literal import LiteralPatchEncoder
from partsym.nn.weights import load_encoder, save_encoder, shipped_weights_path

SMALL = EncoderConfig(edge_widths=(4, 6, 8), k=8, fuse_width=8, head_widths=(16,), out_dim=32)

# Small tensors: torch on one thread for the whole module (the conftest fixture).
pytestmark = pytest.mark.usefixtures("one_torch_thread")

SMALL_VARIANTS = {
    "small": SMALL,
    "small-dynamic-max": EncoderConfig(
        edge_widths=(4, 6),
        k=8,
        fuse_width=8,
        head_widths=(16,),
        dynamic_knn=True,
        neighbour_pooling="max",
    ),
    "small-dynamic-mean-raw": EncoderConfig(
        edge_widths=(5, 3),
        k=6,
        fuse_width=6,
        head_widths=(12, 10),
        dynamic_knn=True,
        l2_normalize=False,
    ),
}


def random_orthogonal(generator: torch.Generator, determinant: int, dtype=torch.float64):
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=generator, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r))
    if torch.det(q) * determinant < 0:
        q[:, 0] = -q[:, 0]
    return q.to(dtype)


def surface_patches(generator: torch.Generator, count: int, n_points: int, dtype=torch.float64):
    """Random quadric patches (2-manifold point sets, like real patches), randomly posed."""
    uv = torch.rand(count, n_points, 2, generator=generator, dtype=torch.float64) * 2 - 1
    curvature = torch.randn(count, 1, 3, generator=generator, dtype=torch.float64)
    height = (curvature[..., :2] * uv**2).sum(-1) + curvature[..., 2] * uv[..., 0] * uv[..., 1]
    points = torch.cat([uv, height.unsqueeze(-1)], dim=-1)
    return (points @ random_orthogonal(generator, 1)).to(dtype)


def trained_encoder(config: EncoderConfig, dtype=torch.float64, seed: int = 0) -> PatchEncoder:
    """An encoder in eval mode whose batch norms hold non-trivial running statistics."""
    torch.manual_seed(seed)
    model = PatchEncoder(config).to(dtype)
    generator = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for _ in range(3):
            model(surface_patches(generator, 6, 96, dtype))
    return model.eval()


@pytest.fixture
def generator() -> torch.Generator:
    return torch.Generator().manual_seed(2024)


# ---------------------------------------------------------------------------------------
# Invariance
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("determinant", [1, -1], ids=["rotation", "reflection"])
@pytest.mark.parametrize("name", list(SMALL_VARIANTS))
def test_invariant_to_rotation_reflection_translation_scale_float64(generator, determinant, name):
    model = trained_encoder(SMALL_VARIANTS[name])
    patches = surface_patches(generator, 4, 96)
    with torch.no_grad():
        z = model(patches)
        for _ in range(3):
            transform = random_orthogonal(generator, determinant)
            shift = torch.randn(4, 1, 3, generator=generator, dtype=torch.float64) * 5
            scale = torch.rand(4, 1, 1, generator=generator, dtype=torch.float64) * 10 + 0.1
            moved = model(patches @ transform * scale + shift)
            torch.testing.assert_close(moved, z, atol=1e-8, rtol=0)


def test_invariant_in_training_mode(generator):
    """Batch statistics are computed from norms, so training mode is invariant too."""
    torch.manual_seed(0)
    model = PatchEncoder(SMALL).double().train()
    patches = surface_patches(generator, 5, 96)
    transform = random_orthogonal(generator, -1)
    torch.testing.assert_close(model(patches @ transform + 3.0), model(patches), atol=1e-8, rtol=0)


def test_default_config_invariant_float32(generator):
    model = trained_encoder(EncoderConfig(), dtype=torch.float32)
    patches = surface_patches(generator, 3, 512, torch.float32)
    with torch.no_grad():
        z = model(patches)
        assert z.shape == (3, 32)
        for determinant in (1, -1):
            transform = random_orthogonal(generator, determinant, torch.float32)
            moved = model(patches @ transform * 0.37 - 2.0)
            torch.testing.assert_close(moved, z, atol=1e-4, rtol=0)


def test_permutation_invariant(generator):
    model = trained_encoder(SMALL_VARIANTS["small-dynamic-max"])
    patches = surface_patches(generator, 3, 96)
    permutation = torch.randperm(96, generator=generator)
    with torch.no_grad():
        torch.testing.assert_close(
            model(patches[:, permutation]), model(patches), atol=1e-10, rtol=0
        )


def test_normalize_patches(generator):
    patches = surface_patches(generator, 3, 50) * 7 + 2
    normalized = normalize_patches(patches)
    torch.testing.assert_close(normalized.mean(dim=1), torch.zeros(3, 3, dtype=torch.float64))
    torch.testing.assert_close(
        normalized.norm(dim=-1).amax(dim=1), torch.ones(3, dtype=torch.float64)
    )
    single = normalize_patches(torch.full((1, 5, 3), 4.0))  # all points coincide
    assert torch.equal(single, torch.zeros(1, 5, 3))


def test_knn_indices_match_brute_force(generator):
    points = surface_patches(generator, 2, 60)
    neighbours = knn_indices(points, 7)
    distances = torch.cdist(points, points)
    expected = distances.argsort(dim=-1)[..., :7]
    assert torch.equal(neighbours.sort(dim=-1).values, expected.sort(dim=-1).values)
    assert knn_indices(points[:, :5], 20).shape == (2, 5, 5)  # k clamped to N


# ---------------------------------------------------------------------------------------
# Fast formulation == literal formulation
# ---------------------------------------------------------------------------------------


def paired_models(config: EncoderConfig, dtype=torch.float64):
    torch.manual_seed(3)
    fast = PatchEncoder(config).to(dtype)
    literal = LiteralPatchEncoder(config).to(dtype)
    literal.load_state_dict(fast.state_dict())
    return fast, literal


def test_state_dict_compatible():
    fast, literal = paired_models(EncoderConfig.paper(), torch.float32)
    assert fast.state_dict().keys() == literal.state_dict().keys()
    PatchEncoder(EncoderConfig.paper()).load_state_dict(literal.state_dict(), strict=True)


@pytest.mark.parametrize(
    ("name", "chunk_floats"),
    [
        ("small", None),
        ("small", 2**14),
        ("small-dynamic-max", None),
        ("small-dynamic-mean-raw", 2**14),
    ],
    ids=["small-one-run", "small-many-runs", "dynamic-max", "dynamic-mean-raw-many-runs"],
)
def test_fast_equals_literal_outputs_gradients_and_statistics(
    generator, name, chunk_floats, monkeypatch
):
    if chunk_floats is not None:  # force the fused edge function through several point runs
        monkeypatch.setattr(encoder_module, "EDGE_CHUNK_FLOATS", chunk_floats)
    fast, literal = paired_models(SMALL_VARIANTS[name])
    patches = surface_patches(generator, 4, 96).requires_grad_()
    weights = torch.randn(4, SMALL_VARIANTS[name].out_dim, generator=generator, dtype=torch.float64)
    for training in (True, False):
        results = []
        for model in (fast, literal):
            model.train(training)
            model.zero_grad()
            patches.grad = None
            z = model(patches)
            (z * weights).sum().backward()
            # VN max pooling's direction map only selects, so it receives no gradient.
            grads = [p.grad for p in model.parameters() if p.grad is not None] + [patches.grad]
            grads = [g.clone() for g in grads]
            results.append((z.detach(), grads, [b.clone() for b in model.buffers()]))
        (z_fast, g_fast, b_fast), (z_lit, g_lit, b_lit) = results
        torch.testing.assert_close(z_fast, z_lit, atol=1e-12, rtol=0)
        for a, b in zip(g_fast, g_lit, strict=True):
            torch.testing.assert_close(a, b, atol=1e-10 * (1 + b.abs().max().item()), rtol=0)
        for a, b in zip(b_fast, b_lit, strict=True):  # running statistics updated alike
            torch.testing.assert_close(a, b, atol=1e-12, rtol=0)


def test_fast_equals_literal_paper_config_float32(generator):
    """Float32 rounding differs between the formulations; train-mode batch norm over two
    patches amplifies it (measured up to ~2e-5), eval mode does not (~1e-7)."""
    fast, literal = paired_models(EncoderConfig.paper(), torch.float32)
    patches = surface_patches(generator, 2, 256, torch.float32)
    with torch.no_grad():
        z_train = fast(patches), literal(patches)
        fast.eval()
        literal.eval()
        z_eval = fast(patches), literal(patches)
    torch.testing.assert_close(*z_train, atol=1e-4, rtol=0)
    torch.testing.assert_close(*z_eval, atol=1e-5, rtol=0)


def test_edge_function_matches_finite_differences(generator):
    """The hand-written backward of the fused edge convolution, against gradcheck."""
    torch.manual_seed(0)
    conv = encoder_module.VNEdgeConv(2, 3).double()
    points = surface_patches(generator, 1, 10)
    neighbours = knn_indices(points, 4)
    x = torch.randn(1, 10, 3, 2, generator=generator, dtype=torch.float64, requires_grad=True)
    params = [
        conv.conv.map_to_feat.weight,
        conv.conv.map_to_dir.weight,
        conv.conv.batchnorm.bn.weight,
    ]
    projection = torch.randn(1, 10, 3, 3, generator=generator, dtype=torch.float64)
    for training in (True, False):
        conv.train(training)
        # One scalar output: one analytical backward instead of one per output element.
        assert torch.autograd.gradcheck(
            lambda x, *_: (conv(x, neighbours) * projection).sum(), (x, *params)
        )


# ---------------------------------------------------------------------------------------
# Construction, output, device
# ---------------------------------------------------------------------------------------


def test_deterministic_construction_and_output(generator):
    patches = surface_patches(generator, 3, 96, torch.float32)
    states, outputs = [], []
    for _ in range(2):
        torch.manual_seed(11)
        model = PatchEncoder(SMALL).eval()
        states.append(model.state_dict())
        with torch.no_grad():
            outputs.append(model(patches))
    for key in states[0]:
        assert torch.equal(states[0][key], states[1][key]), key
    assert torch.equal(outputs[0], outputs[1])


def test_output_normalisation(generator):
    patches = surface_patches(generator, 3, 96, torch.float32)
    torch.manual_seed(0)
    with torch.no_grad():
        z = PatchEncoder(SMALL).eval()(patches)
        raw = PatchEncoder(SMALL_VARIANTS["small-dynamic-mean-raw"]).eval()(patches)
    torch.testing.assert_close(z.norm(dim=1), torch.ones(3))
    assert not torch.allclose(raw.norm(dim=1), torch.ones(3))


def test_eval_chunks_give_the_same_result(generator):
    patches = surface_patches(generator, 7, 96)
    model = trained_encoder(SMALL)
    with torch.no_grad():
        whole = model(patches)
        model.config = EncoderConfig(**{**SMALL.__dict__, "inference_chunk": 2})
        chunked = model(patches)
    torch.testing.assert_close(chunked, whole, atol=1e-12, rtol=0)


def test_config_validation_and_round_trip():
    config = EncoderConfig.paper()
    assert EncoderConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown"):
        EncoderConfig.from_dict({"widths": [1]})
    with pytest.raises(ValueError):
        EncoderConfig(neighbour_pooling="sum")
    with pytest.raises(ValueError):
        EncoderConfig(edge_widths=())


def test_rejects_bad_input_shape():
    with pytest.raises(ValueError, match=r"\(B, N, 3\)"):
        PatchEncoder(SMALL)(torch.zeros(2, 10, 2))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu(generator):
    model = trained_encoder(SMALL, dtype=torch.float32)
    patches = surface_patches(generator, 4, 96, torch.float32)
    with torch.no_grad():
        on_cpu = model(patches)
        on_gpu = model.to("cuda")(patches.to("cuda")).cpu()
    torch.testing.assert_close(on_gpu, on_cpu, atol=1e-4, rtol=0)


# ---------------------------------------------------------------------------------------
# embed, save_encoder, load_encoder
# ---------------------------------------------------------------------------------------


def test_embed_numpy_batched(generator):
    model = trained_encoder(SMALL, dtype=torch.float32)
    model.train()
    patches = surface_patches(generator, 10, 96).numpy()
    z = embed(patches, model, batch_size=3)
    assert z.shape == (10, 32) and z.dtype == np.float32
    np.testing.assert_allclose(z, embed(patches * 4.0 + 1.0, model, batch_size=256), atol=1e-5)
    assert model.training  # mode restored
    assert embed(np.zeros((0, 96, 3)), model).shape == (0, 32)


def test_embed_rejects_bad_input():
    model = PatchEncoder(SMALL)
    with pytest.raises(InputError, match="shape"):
        embed(np.zeros((4, 96)), model)
    bad = np.zeros((2, 96, 3))
    bad[1, 5, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        embed(bad, model)


def test_save_and_load_round_trip(tmp_path: Path, generator):
    model = trained_encoder(SMALL, dtype=torch.float32)
    extra = {"training": {"loss": "nt-xent", "epochs": 3}, "data_fingerprint": "abc123"}
    path = save_encoder(model, tmp_path / "models" / "encoder.pt", extra=extra)
    assert sorted(p.name for p in path.parent.iterdir()) == ["encoder.pt"]  # no temporaries
    loaded = load_encoder(path)
    assert not loaded.training and loaded.config == model.config
    assert loaded.provenance["extra"] == extra
    assert loaded.provenance["source"] == str(path)
    patches = surface_patches(generator, 3, 96, torch.float32).numpy()
    np.testing.assert_array_equal(embed(patches, loaded), embed(patches, model))


def test_save_rejects_non_json_extra(tmp_path: Path):
    with pytest.raises(ValueError, match="JSON"):
        save_encoder(PatchEncoder(SMALL), tmp_path / "e.pt", extra={"array": np.zeros(2)})


def test_load_errors(tmp_path: Path):
    with pytest.raises(InputError, match="not found"):
        load_encoder(tmp_path / "missing.pt")
    with pytest.raises(InputError, match="pretrained-none.pt") as error:
        load_encoder("pretrained-none")  # no shipped weights of that name
    # the message lists what is shipped, and says what an old name is called now
    assert "shipped: pretrained-symcl, pretrained-symcl-vn, pretrained-symml" in str(error.value)
    with pytest.raises(InputError, match="it is now called 'pretrained-symml'"):
        load_encoder("pretrained-symml-descriptor")
    not_encoder = tmp_path / "other.pt"
    torch.save({"something": 1}, not_encoder)
    with pytest.raises(InputError, match="not a partsym encoder"):
        load_encoder(not_encoder)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable"):
        load_encoder(garbage)


def test_named_weights_lookup(tmp_path: Path, monkeypatch):
    assert shipped_weights_path("pretrained-symcl").parts[-2:] == ("weights", "pretrained-symcl.pt")
    save_encoder(PatchEncoder(SMALL), tmp_path / "pretrained-symcl.pt", extra={})
    monkeypatch.setattr(
        weights_module, "shipped_weights_path", lambda name: tmp_path / f"{name}.pt"
    )
    assert load_encoder("pretrained-symcl").config == SMALL
