"""The real-mesh evaluation set (partsym.datasets.real) and retrieval shapes built from it
(partsym.bench.retrieval), on stand-in source folders made here."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import trimesh

from partsym.bench.retrieval import build_retrieval_shape, load_or_build, retrieval_rows
from partsym.datasets.real import (
    MIN_FACES,
    build_real_meshes,
    find_candidates,
    read_manifest,
    render_openscad,
    sha256_of,
)
from partsym.errors import InputError
from partsym.icp.align import icp_distance


@pytest.fixture
def sources(tmp_path):
    """A stand-in for assimp's models: a sphere, the same sphere scaled in another format,
    a cube (too few faces), a broken file, and an 'invalid' folder that is never read."""
    root = tmp_path / "assimp"
    (root / "STL").mkdir(parents=True)
    (root / "PLY").mkdir()
    (root / "invalid").mkdir()
    sphere = trimesh.creation.icosphere(subdivisions=3)
    sphere.export(root / "STL" / "ball.stl")
    trimesh.Trimesh(sphere.vertices * 3.0, sphere.faces).export(root / "PLY" / "ball_big.ply")
    trimesh.creation.box().export(root / "PLY" / "cube.ply")
    (root / "PLY" / "broken.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 9\n")
    trimesh.creation.icosphere().export(root / "invalid" / "bad.stl")
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    torus.export(root / "STL" / "ring.stl")
    return root


def test_candidates_and_manifest(tmp_path, sources):
    candidates = find_candidates(None, sources, wheel_folders=())
    assert [c.name for c in candidates] == [
        "assimp-PLY_ball_big", "assimp-PLY_broken", "assimp-PLY_cube",
        "assimp-STL_ball", "assimp-STL_ring",
    ]  # fmt: skip
    cache = tmp_path / "cache"
    manifest = build_real_meshes(cache, candidates, progress=False)
    kept = {e["name"]: e for e in manifest.meshes}
    rejected = {e["name"]: e["reason"] for e in manifest.rejected}
    # The big ball comes first by name and is kept; the STL ball is the same mesh.
    assert set(kept) == {"assimp-PLY_ball_big", "assimp-STL_ring"}
    assert rejected["assimp-STL_ball"] == "the same mesh as assimp-PLY_ball_big"
    assert rejected["assimp-PLY_cube"] == f"12 faces (< {MIN_FACES})"
    assert "end_header" in rejected["assimp-PLY_broken"]  # the loader's own message
    for entry in manifest.meshes:
        assert entry["sha256"] == sha256_of(cache / entry["file"])
        assert entry["origin_sha256"] == sha256_of(entry["origin"])
        assert entry["faces"] == len(trimesh.load(cache / entry["file"]).faces)
    assert not (cache / "meshes" / "assimp-PLY_cube.ply").exists()  # rejected files are removed
    on_disk = json.loads((cache / "manifest.json").read_text())
    assert on_disk["meshes"] == manifest.meshes and on_disk["rejected"] == manifest.rejected
    assert read_manifest(cache).paths(cache) == manifest.paths(cache)
    # A rebuild gives the same manifest; a changed cached file is refused on reading.
    assert build_real_meshes(cache, candidates, progress=False).meshes == manifest.meshes
    with open(cache / manifest.meshes[0]["file"], "ab") as handle:
        handle.write(b"\n")
    with pytest.raises(InputError, match="changed since the manifest"):
        read_manifest(cache)
    with pytest.raises(InputError, match="no real-mesh manifest"):
        read_manifest(tmp_path / "nowhere")


def test_folder_digest_covers_names_and_bytes(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.txt").write_text("1")
    first = sha256_of(tmp_path / "a")
    (tmp_path / "a" / "x.txt").rename(tmp_path / "a" / "y.txt")
    assert sha256_of(tmp_path / "a") != first


@pytest.mark.skipif(shutil.which("openscad") is None, reason="openscad is not installed")
def test_openscad_render(tmp_path):
    program = tmp_path / "thing.scad"
    program.write_text("difference() { cube(10, center=true); sphere(6, $fn=24); }\n")
    render_openscad(program, tmp_path / "thing.stl")
    mesh = trimesh.load(tmp_path / "thing.stl")
    assert len(mesh.faces) > 50 and np.allclose(mesh.extents, 10, atol=1e-6)
    flat = tmp_path / "flat.scad"
    flat.write_text("square(3);\n")
    with pytest.raises(InputError, match="not a 3D object"):
        render_openscad(flat, tmp_path / "flat.stl")
    assert not list(tmp_path.glob("flat*.stl"))  # no partial file left


def test_openscad_missing_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="openscad is not installed"):
        render_openscad(tmp_path / "x.scad", tmp_path / "x.stl", binary="no-such-openscad")


def test_retrieval_shape_takes_the_better_direction(tmp_path, sources):
    options = {"points": 2048, "centres": 32, "patches": 6, "size": 256, "restarts": 4}
    path = sources / "STL" / "ring.stl"
    shape = build_retrieval_shape(path, **options, n_jobs=1)
    assert shape.patches.shape == (6, 512, 3) and shape.patches.dtype == np.float32
    assert np.array_equal(shape.matrix, shape.matrix.T) and not np.diag(shape.matrix).any()
    assert np.array_equal(shape.matrix, np.minimum(shape.directed, shape.directed.T))
    # Independently: each directed entry is icp_distance of that ordered pair.
    for i, j in [(0, 1), (1, 0), (2, 5)]:
        expected = icp_distance(shape.patches[i].astype(np.float64),
                                shape.patches[j].astype(np.float64), restarts=4)  # fmt: skip
        assert shape.directed[i, j] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    # A torus: patches centred at the same angle around the tube are copies (rotation
    # about the axis, reflections); measured 5 of the 15 pairs within delta_sim.
    assert 3 <= shape.positives < 15
    cached = load_or_build(tmp_path / "r.npz", path, **options)
    again = load_or_build(tmp_path / "r.npz", path, **options)
    assert np.array_equal(cached.matrix, again.matrix) and np.array_equal(cached.matrix, shape.matrix)
    modified = (tmp_path / "r.npz").stat().st_mtime_ns
    load_or_build(tmp_path / "r.npz", path, **dict(options, restarts=5))  # rebuilt
    assert (tmp_path / "r.npz").stat().st_mtime_ns != modified
    rows = retrieval_rows({"first-coordinate": lambda p: p[:, :, 0].astype(np.float64)}, [shape])
    assert [r["shape"] for r in rows] == ["ring", "pooled"]
    assert rows[0]["pairs"] == 15 and rows[0]["positives"] == shape.positives
