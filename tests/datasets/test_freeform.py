"""Tests of the Freeform extra category (partsym.datasets.freeform).

Every style is built directly (``build_freeform(..., style=...)``) for several seeds,
so each one is covered whatever the dataset's draws; the ground truth is checked
by registration with the *known* transforms (the vertex order of a copy is the
template's), from memory and from the written files; the category goes through
the same path as every other one (``plan`` / ``write_dataset`` / the PartNet reader).
"""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest
import trimesh

from partsym.datasets import EXTRA_CATEGORIES, generate_shape, plan, write_dataset
from partsym.datasets.assembly import Assembly, part_size, shape_descriptor
from partsym.datasets.freeform import FREEFORM_STYLES, build_freeform
from partsym.datasets.index import plan_dataset
from partsym.datasets.synthetic import MAX_PARTS
from partsym.io.partnet import index_partnet, leaf_parts, load_partnet_shape, read_hierarchy

SEEDS = range(6)
SIGMA = 0.002
# The kind each group must have, by style and part name: mirrored limbs and lugs are
# reflections, mirrored fans of legs and the four corner pods (two mirrors) mixed,
# rows and grids translations, features around an axis rotations.
KINDS = {
    "creature": {"front_leg": "reflection", "hind_leg": "reflection", "ear": "reflection",
                 "horn": "reflection", "leg": "mixed", "palp": "reflection"},
    "vase": {"handle": "rotation", "bump": "rotation", "flute": "rotation"},
    "knot": {"arm": "rotation", "eye": "rotation"},
    "block": {"boss": "translation", "rib": "translation", "lug": "reflection"},
    "shell": {"rib": "rotation", "foot": "rotation", "stay": "rotation", "tip": "rotation"},
    "superquadric": {"side_pod": "reflection", "corner_pod": "mixed"},
}  # fmt: skip


def _build(style: str, seed: int):
    """One finalised assembly of ``style``: (parts, groups, templates, style dict)."""
    asm = Assembly("freeform", np.random.default_rng([seed, 1]), SIGMA)
    build_freeform(asm, np.random.default_rng([seed, 0]), style=style)
    _, parts, groups, templates, _ = asm.finalize(np.random.default_rng([seed, 2]))
    return parts, groups, templates, dict(asm.style)


@pytest.fixture(scope="module")
def built() -> dict:
    return {(style, seed): _build(style, seed) for style in FREEFORM_STYLES for seed in SEEDS}


def test_registered_as_extra_category():
    assert "Freeform" in EXTRA_CATEGORIES
    specs = plan(["Freeform"], per_category=3, seed=0)
    assert [s.anno_id for s in specs] == ["freeform_0000", "freeform_0001", "freeform_0002"]
    with pytest.raises(ValueError, match="unknown freeform style"):
        build_freeform(Assembly("freeform", np.random.default_rng(0), SIGMA),
                       np.random.default_rng(0), style="teapot")  # fmt: skip


def test_every_style_builds_closed_meshes(built):
    for (style, seed), (parts, groups, _, drawn) in built.items():
        where = f"{style} seed {seed}"
        assert drawn["style"] == style
        assert groups, f"{where}: no symmetry group"
        assert 3 <= len(parts) <= MAX_PARTS, where
        faces = sum(piece.n_faces for part in parts.values() for piece in part.pieces)
        assert 1_000 <= faces <= 14_000, f"{where}: {faces} faces"
        for part in parts.values():
            for piece in part.pieces:
                mesh = trimesh.Trimesh(piece.vertices, piece.faces, process=False)
                assert mesh.is_watertight and mesh.is_winding_consistent, f"{where}: {part.name}"
                assert piece.signed_volume() > 0, f"{where}: {part.name} has inward normals"


def test_group_kinds(built):
    seen = Counter()
    for (style, seed), (_, groups, _, _) in built.items():
        for group in groups:
            assert group.kind == KINDS[style][group.names[0]], f"{style} {seed}: {group.names[0]}"
            assert len(set(group.names)) == 1
            seen[group.kind] += 1
    assert set(seen) == {"translation", "rotation", "reflection", "mixed"}


def test_copies_match_under_the_known_transforms(built):
    """Template -> part by T_i, and part i -> part j by T_j T_i^-1, to the noise level."""
    for (style, seed), (parts, groups, templates, _) in built.items():
        for group, template in zip(groups, templates, strict=True):
            transforms = np.asarray(group.transforms)
            linear = transforms[:, :3, :3]
            assert np.allclose(linear @ linear.transpose(0, 2, 1), np.eye(3), atol=1e-9)
            assert np.allclose(np.abs(np.linalg.det(linear)), 1.0)
            unit = SIGMA * part_size(template.vertices)
            meshes = [parts[pid].mesh for pid in group.part_ids]
            for mesh, matrix in zip(meshes, transforms, strict=True):
                placed = template.vertices @ matrix[:3, :3].T + matrix[:3, 3]
                error = np.linalg.norm(mesh.vertices - placed, axis=1)
                assert np.sqrt(np.mean(error**2)) < 1.5 * unit, f"{style} {seed}"
                assert error.max() < 6.0 * unit
            # Relative alignment of the perturbed copies: two independent noises.
            first, inverse = meshes[0], np.linalg.inv(transforms[0])
            for mesh, matrix in zip(meshes[1:], transforms[1:], strict=True):
                relative = matrix @ inverse
                moved = first.vertices @ relative[:3, :3].T + relative[:3, 3]
                error = np.linalg.norm(mesh.vertices - moved, axis=1)
                assert np.sqrt(np.mean(error**2)) < 1.5 * np.sqrt(2) * unit, f"{style} {seed}"
                assert np.allclose(np.sort(np.linalg.eigvalsh(np.cov(mesh.vertices.T))),
                                   np.sort(np.linalg.eigvalsh(np.cov(first.vertices.T))),
                                   rtol=0.05, atol=(6 * unit) ** 2)  # fmt: skip


def test_groups_are_distinct(built):
    """Templates of different groups and single parts are no copies of each other
    (the generator's own check, restated: some descriptor component differs by 10 %)."""
    for (style, seed), (parts, groups, templates, _) in built.items():
        grouped = {pid for g in groups for pid in g.part_ids}
        meshes = list(templates) + [p.mesh for pid, p in parts.items() if pid not in grouped]
        descriptors = [shape_descriptor(m) for m in meshes]
        for i in range(len(meshes)):
            for j in range(i + 1, len(meshes)):
                a, b = descriptors[i], descriptors[j]
                assert np.max(np.abs(a - b) / np.maximum(a, b)) > 0.1, f"{style} {seed}: {i}, {j}"


def test_variants_and_counts(built):
    drawn = [style_dict for _, _, _, style_dict in built.values()]
    assert {d["body"] for d in drawn if d["style"] == "creature"} == {"quadruped", "spider"}
    assert {d["shell"] for d in drawn if d["style"] == "shell"} == {"bowl", "canopy"}
    for _, groups, _, _ in built.values():
        for group in groups:
            assert 2 <= len(group.part_ids) <= 20


def test_generation_is_deterministic():
    for spec in plan(["Freeform"], per_category=6, seed=3):
        first, again = generate_shape(spec), generate_shape(spec)
        assert first.ground_truth() == again.ground_truth()
        assert first.style == again.style
        for pid, part in first.parts.items():
            for a, b in zip(part.pieces, again.parts[pid].pieces, strict=True):
                assert np.array_equal(a.vertices, b.vertices)
                assert np.array_equal(a.faces, b.faces)
    # Same rng, same geometry, also when a style is named.
    one, two = _build("knot", 4), _build("knot", 4)
    assert all(np.array_equal(one[0][k].mesh.vertices, two[0][k].mesh.vertices) for k in one[0])


def test_dataset_draws_every_style():
    shapes = [generate_shape(spec) for spec in plan(["Freeform"], per_category=40, seed=0)]
    assert {s.style["style"] for s in shapes} == set(FREEFORM_STYLES)
    assert all(s.groups for s in shapes)
    assert max(s.attempts for s in shapes) <= 3


def test_loads_through_the_dataset_path(tmp_path):
    specs = write_dataset(tmp_path, categories=("Freeform",), per_category=5, seed=2)
    planned = plan_dataset({"kind": "synthetic", "categories": ["Freeform"],
                            "per_category": 5, "seed": 2})  # fmt: skip
    assert [p.sid for p in planned] == [s.anno_id for s in specs]
    entries = index_partnet(tmp_path, categories=["Freeform"])
    assert sorted(e.sid for e in entries) == sorted(s.anno_id for s in specs)
    for entry in entries:
        directory = tmp_path / "data_v0" / entry.sid
        shape = load_partnet_shape(directory)
        leaves = leaf_parts(read_hierarchy(directory / "result_after_merging.json"))
        assert shape.part_ids == [leaf.id for leaf in leaves]
        assert set(np.unique(shape.face_part)) == set(range(len(leaves)))
        meta = json.loads((directory / "meta.json").read_text())
        assert meta["model_cat"] == "Freeform" and meta["style"]["style"] in FREEFORM_STYLES
        gt = json.loads((directory / "gt_groups.json").read_text())
        assert gt["category"] == "Freeform" and gt["groups"]
        # From the files alone: the written transforms align the written copies.
        index_of = {pid: k for k, pid in enumerate(shape.part_ids)}
        for group in gt["groups"]:
            transforms = np.asarray(group["transforms"])
            points = [shape.vertices[np.unique(shape.faces[shape.face_part == index_of[pid]])]
                      for pid in group["parts"]]  # fmt: skip
            unit = gt["perturbation"] * part_size(points[0])
            for pts, matrix in zip(points[1:], transforms[1:], strict=True):
                relative = matrix @ np.linalg.inv(transforms[0])
                moved = points[0] @ relative[:3, :3].T + relative[:3, 3]
                error = np.linalg.norm(pts - moved, axis=1)
                assert np.sqrt(np.mean(error**2)) < 2.5 * unit + 2e-6, entry.sid
