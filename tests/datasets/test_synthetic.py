"""Tests of the embedded synthetic dataset generator (partsym.datasets.synthetic).

The ground-truth checks use no registration: a part's *signature* is invariant to
rigid motions and reflections (quantiles of the sorted pairwise distances between its
vertices, and the exact area and principal second moments of its surface), so copies
must agree within the perturbation and distinct parts must not.
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.distance import pdist

from partsym.datasets import CATEGORIES, generate_shape, plan, write_dataset, write_shape
from partsym.datasets.beds import BED_STYLES
from partsym.datasets.chairs import BACK_STYLES, BASE_STYLES
from partsym.datasets.freeform import FREEFORM_STYLES
from partsym.datasets.lamps import LAMP_STYLES
from partsym.datasets.mechanical import MECHANICAL_STYLES
from partsym.datasets.storage import STORAGE_STYLES
from partsym.datasets.synthetic import MAX_PARTS, category_key
from partsym.datasets.tables import TOP_SHAPES

# Signature tolerances in units of (perturbation sigma x part size): copies stay below
# them (observed maxima over 200 shapes: 4.6 and 2.7), distinct parts exceed one of
# them (observed minimum score 1.7). The size is the generator's length scale of the
# noise: twice the largest distance of a vertex from the vertex centroid.
D2_TOLERANCE = 7.0
MOMENT_TOLERANCE = 4.0
QUANTILES = np.linspace(0.01, 0.99, 50)
MAX_SIGNATURE_VERTICES = 600


# --------------------------------------------------------------------------- helpers


def _triangles(vertices: np.ndarray, faces: np.ndarray):
    return vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]


def _moments(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``[sqrt(area), sqrt of the 3 eigenvalues of the surface covariance]``, exact."""
    a, b, c = _triangles(vertices, faces)
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = areas.sum()
    centroid = (areas[:, None] * (a + b + c) / 3).sum(axis=0) / total
    a, b, c = a - centroid, b - centroid, c - centroid
    covariance = sum(np.einsum("n,ni,nj->ij", areas / 12, x, x) for x in (a + b + c, a, b, c))
    eigenvalues = np.clip(np.linalg.eigvalsh(covariance / total), 0, None)
    return np.concatenate([[np.sqrt(total)], np.sqrt(np.sort(eigenvalues))])


def _size(vertices: np.ndarray) -> float:
    return 2.0 * float(np.max(np.linalg.norm(vertices - vertices.mean(axis=0), axis=1)))


def _signature(mesh) -> tuple[np.ndarray, np.ndarray, float]:
    """Rigid- and reflection-invariant signature: D2 quantiles, moments, size.

    The vertices are subsampled by a fixed stride, so copies of one template (same
    vertex order) keep corresponding subsets.
    """
    stride = max(1, len(mesh.vertices) // MAX_SIGNATURE_VERTICES)
    d2 = np.quantile(pdist(mesh.vertices[::stride]), QUANTILES)
    return d2, _moments(mesh.vertices, mesh.faces), _size(mesh.vertices)


def _score(sig_a, sig_b, sigma: float) -> float:
    """Signature difference over its tolerance: <= 1 for copies, > 1 for distinct parts."""
    unit = sigma * max(sig_a[2], sig_b[2])
    return max(
        np.max(np.abs(sig_a[0] - sig_b[0])) / (D2_TOLERANCE * unit),
        np.max(np.abs(sig_a[1] - sig_b[1])) / (MOMENT_TOLERANCE * unit),
    )


def _walk(node: dict, depth: int = 0):
    yield node, depth
    for child in node.get("children", []):
        yield from _walk(child, depth + 1)


def _read_json(path: Path):
    return json.loads(path.read_text())


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> tuple[Path, list]:
    root = tmp_path_factory.mktemp("synthetic")
    # Without the d_ICP separation check (its re-draws cost seconds per chair or bed):
    # these tests check the layout, which the check does not change.
    specs = write_dataset(root, per_category=3, seed=0, separate=frozenset())
    return root, specs


@pytest.fixture(scope="module")
def shapes() -> list:
    """In-memory shapes, enough for every style to appear.

    Drawn without the d_ICP separation check, which would take minutes for these 176
    shapes: they test the templates, copies and styles; the check has its own tests
    (test_separation.py, tests/annotate).
    """
    specs = plan(("Chair", "Table"), per_category=36, seed=5)
    specs += plan(("StorageFurniture", "Bed", "Lamp", "Mechanical", "Freeform"), per_category=16,
                  seed=5)
    return [generate_shape(spec, separate=frozenset()) for spec in specs]


# --------------------------------------------------------------------------- plan


def test_plan_is_cheap_and_deterministic():
    start = time.perf_counter()
    specs = plan(per_category=2000, seed=1)
    elapsed = time.perf_counter() - start
    assert len(specs) == 2000 * len(CATEGORIES)
    assert elapsed < 3.0, f"plan took {elapsed:.2f} s for {len(specs)} shapes"
    assert specs == plan(per_category=2000, seed=1)
    assert len({s.seed for s in specs}) == len(specs)
    assert len({s.model_id for s in specs}) == len(specs)
    assert all(len(s.model_id) == 32 and int(s.model_id, 16) >= 0 for s in specs)


def test_plan_is_stable_when_it_grows():
    small = plan(categories=("Chair", "Table"), per_category=5, seed=3)
    large = plan(per_category=40, seed=3)
    by_id = {s.anno_id: s for s in large}
    assert all(by_id[s.anno_id] == s for s in small)
    assert plan(categories=("Table",), per_category=5, seed=3) == [
        s for s in small if s.category == "Table"
    ]
    assert [s.anno_id for s in small[:3]] == ["chair_0000", "chair_0001", "chair_0002"]
    assert category_key("StorageFurniture") == "storage_furniture"
    assert plan(per_category=2, seed=4)[0].seed != small[0].seed


def test_plan_counts_per_category():
    mixed = plan(
        categories=("Chair", "Table", "Bed"), per_category={"Chair": 7, "default": 3}, seed=3
    )
    counts = {c: sum(s.category == c for s in mixed) for c in ("Chair", "Table", "Bed")}
    assert counts == {"Chair": 7, "Table": 3, "Bed": 3}
    # the shapes of each category are those of that count alone
    assert [s for s in mixed if s.category == "Chair"] == plan(["Chair"], per_category=7, seed=3)
    assert [s for s in mixed if s.category == "Bed"] == plan(["Bed"], per_category=3, seed=3)
    with pytest.raises(ValueError, match="no count for 'Table'"):
        plan(["Chair", "Table"], per_category={"Chair": 2})
    # the bench config's counts: 24 test chairs, at least 8 test shapes elsewhere
    bench = plan(per_category={"Chair": 112, "default": 41}, seed=0)
    tests = {c: sum(s.category == c and s.split == "test" for s in bench) for c in CATEGORIES}
    assert tests["Chair"] >= 24 and min(tests.values()) >= 8


def test_plan_splits():
    for n in (1, 2, 3, 8):
        for category in CATEGORIES:
            splits = [s.split for s in plan([category], per_category=n)]
            assert "test" in splits
            if n >= 2:
                assert "train" in splits
    splits = [s.split for s in plan(["Chair"], per_category=2000)]
    fractions = [splits.count(k) / len(splits) for k in ("train", "val", "test")]
    assert np.allclose(fractions, (0.7, 0.1, 0.2), atol=0.02)
    assert {s.split for s in plan(["Bed"], 50, split_fractions=(1, 0, 0))} <= {"train", "test"}


def test_plan_rejects_bad_arguments():
    with pytest.raises(ValueError):
        plan(["Sofa"])
    with pytest.raises(ValueError):
        plan(per_category=-1)
    with pytest.raises(ValueError):
        plan(split_fractions=(0.5, 0.5))
    assert plan(per_category=0) == []


# --------------------------------------------------------------------------- writing


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_write_dataset_is_byte_identical(tmp_path):
    # Lamps are drawn with the separation check, chairs without (their re-draws take
    # seconds): both paths must write the same bytes twice.
    args = dict(
        categories=("Chair", "StorageFurniture", "Lamp"),
        per_category=2,
        seed=9,
        separate={"Lamp"},
    )
    write_dataset(tmp_path / "a", **args)
    write_dataset(tmp_path / "b", **args)
    first, second = _tree_bytes(tmp_path / "a"), _tree_bytes(tmp_path / "b")
    assert first.keys() == second.keys()
    assert all(first[k] == second[k] for k in first)
    assert not any(".tmp" in k for k in first)

    write_dataset(tmp_path / "c", **{**args, "seed": 10})
    other = _tree_bytes(tmp_path / "c")
    gt = "data_v0/chair_0000/gt_groups.json"
    assert other[gt] != first[gt]


def test_rewrite_removes_stale_objs(tmp_path):
    specs = plan(["Table"], per_category=1, seed=0)
    directory = write_shape(generate_shape(specs[0]), tmp_path)
    stale = directory / "objs" / "original-999.obj"
    stale.write_text("v 0 0 0\n")
    write_shape(generate_shape(specs[0]), tmp_path)
    assert not stale.exists()


def test_layout_is_partnet(dataset):
    root, specs = dataset
    for spec in specs:
        directory = root / "data_v0" / spec.anno_id
        meta = _read_json(directory / "meta.json")
        assert meta["model_cat"] == spec.category
        assert meta["anno_id"] == spec.anno_id
        assert meta["model_id"] == spec.model_id

        tree = _read_json(directory / "result_after_merging.json")
        assert isinstance(tree, list) and len(tree) == 1
        nodes = list(_walk(tree[0]))
        ids = [node["id"] for node, _ in nodes]
        assert len(ids) == len(set(ids)) and all(isinstance(i, int) for i in ids)
        leaf_objs = []
        for node, _ in nodes:
            assert {"id", "name", "text", "objs"} <= node.keys()
            assert node["name"] == node["name"].lower() and " " not in node["name"]
            assert node["text"] and node["text"][0].isupper()
            if "children" in node:
                assert node["children"], "internal nodes have children"
                union = [obj for child in node["children"] for obj in child["objs"]]
                assert sorted(node["objs"]) == sorted(union)
            else:
                assert node["objs"], "every leaf has geometry"
                leaf_objs += node["objs"]
        assert max(depth for _, depth in nodes) >= 2
        assert len(leaf_objs) == len(set(leaf_objs)), "an obj belongs to one leaf"
        on_disk = sorted(p.stem for p in (directory / "objs").glob("*.obj"))
        assert on_disk == sorted(leaf_objs)
        assert all(name.startswith(("original-", "new-")) for name in leaf_objs)

        faces = 0
        for name in leaf_objs:
            mesh = trimesh.load(directory / "objs" / f"{name}.obj", process=False, force="mesh")
            assert mesh.is_watertight and mesh.is_winding_consistent
            assert mesh.volume > 0, f"{spec.anno_id}/{name} has inward normals"
            faces += len(mesh.faces)
        assert faces < 40_000


def test_geometry_is_in_metres_and_y_up(dataset):
    root, specs = dataset
    heights = {
        "Chair": (0.6, 1.3),
        "Table": (0.35, 0.9),
        "StorageFurniture": (0.6, 2.2),
        "Bed": (0.8, 2.3),
        "Lamp": (0.3, 2.0),
    }
    for spec in specs:
        objs = (root / "data_v0" / spec.anno_id / "objs").glob("*.obj")
        points = np.concatenate(
            [trimesh.load(p, process=False, force="mesh").vertices for p in objs]
        )
        low, high = points.min(axis=0), points.max(axis=0)
        assert heights[spec.category][0] < high[1] - low[1] < heights[spec.category][1]
        if spec.category != "Lamp":  # chandeliers hang
            assert abs(low[1]) < 0.01, f"{spec.anno_id} does not stand on y = 0"


def test_split_files_partition_the_shapes(dataset):
    root, specs = dataset
    split_dir = root / "stats" / "train_val_test_split"
    for category in CATEGORIES:
        seen = []
        for split in ("train", "val", "test"):
            records = _read_json(split_dir / f"{category}.{split}.json")
            assert all(set(r) == {"anno_id", "model_id"} for r in records)
            expected = [s for s in specs if s.category == category and s.split == split]
            assert [r["anno_id"] for r in records] == [s.anno_id for s in expected]
            seen += [r["anno_id"] for r in records]
        assert sorted(seen) == sorted(s.anno_id for s in specs if s.category == category)
        assert len(seen) == len(set(seen))


def test_gt_groups_file(dataset):
    root, specs = dataset
    for spec in specs:
        directory = root / "data_v0" / spec.anno_id
        gt = _read_json(directory / "gt_groups.json")
        assert gt["anno_id"] == spec.anno_id and gt["category"] == spec.category
        assert gt["seed"] == spec.seed and 0.0005 <= gt["perturbation"] <= 0.005
        tree = _read_json(directory / "result_after_merging.json")[0]
        leaves = {n["id"]: n for n, _ in _walk(tree) if "children" not in n}
        assert len(leaves) <= MAX_PARTS
        grouped = [pid for g in gt["groups"] for pid in g["parts"]]
        assert len(grouped) == len(set(grouped)), "a part is in at most one group"
        for group in gt["groups"]:
            assert len(group["parts"]) >= 2 and set(group["parts"]) <= leaves.keys()
            assert group["names"] == [leaves[p]["name"] for p in group["parts"]]
            transforms = np.asarray(group["transforms"])
            assert transforms.shape == (len(group["parts"]), 4, 4)
            assert np.allclose(transforms[:, 3], [0, 0, 0, 1])
            linear = transforms[:, :3, :3]
            assert np.allclose(linear @ linear.transpose(0, 2, 1), np.eye(3), atol=1e-6)
            relative = linear @ np.linalg.inv(linear[0])
            dets = np.linalg.det(relative)
            moved = [not np.allclose(r, np.eye(3), atol=1e-6) for r in relative]
            expected = (
                "translation"
                if not any(moved)
                else "rotation"
                if all(dets > 0)
                else "reflection"
                if all(d < 0 for d, m in zip(dets, moved, strict=True) if m)
                else "mixed"
            )
            assert group["kind"] == expected
        group_of = {pid: k for k, g in enumerate(gt["groups"]) for pid in g["parts"]}
        for near in gt["near_misses"]:
            assert set(near["parts"]) <= leaves.keys() and near["reason"]
            classes = {group_of.get(pid, ("single", pid)) for pid in near["parts"]}
            assert len(classes) >= 2, "near-miss parts are never all in one group"


# --------------------------------------------------------------------------- ground truth


def test_generation_is_deterministic_and_fast():
    specs = plan(per_category=2, seed=21)
    start = time.perf_counter()
    # Fast without the d_ICP separation check; with it a chair or a bed takes 0.2-80 s
    # of re-draws (docs/dataset.md), which the agreement tests and script measure.
    first = [generate_shape(s, separate=frozenset()) for s in specs]
    elapsed = (time.perf_counter() - start) / len(specs)
    assert elapsed < 0.5, f"{elapsed:.2f} s per shape"
    for spec, shape in zip(specs, first, strict=True):
        again = generate_shape(spec, separate=frozenset())
        assert again.ground_truth() == shape.ground_truth()
        for pid, part in shape.parts.items():
            for a, b in zip(part.pieces, again.parts[pid].pieces, strict=True):
                assert np.array_equal(a.vertices, b.vertices)
                assert np.array_equal(a.faces, b.faces)


def test_copies_agree_and_distinct_parts_differ(shapes):
    worst_copy, closest_distinct, closest_near_miss = 0.0, np.inf, np.inf
    for shape in shapes:
        signatures = {pid: _signature(part.mesh) for pid, part in shape.parts.items()}
        sigma = shape.perturbation

        def score(a: int, b: int) -> float:
            return _score(signatures[a], signatures[b], sigma)  # noqa: B023

        group_of = {pid: k for k, g in enumerate(shape.groups) for pid in g.part_ids}
        for group in shape.groups:
            for a, b in itertools.combinations(group.part_ids, 2):
                worst_copy = max(worst_copy, score(a, b))
                assert score(a, b) <= 1.0, f"{shape.spec.anno_id}: copies {a}, {b} differ"
        near_pairs = set()
        for near in shape.near_misses:
            for a, b in itertools.combinations(near.part_ids, 2):
                if group_of.get(a, -1) != group_of.get(b, -2):
                    near_pairs.add(frozenset((a, b)))
                    closest_near_miss = min(closest_near_miss, score(a, b))
                    assert score(a, b) > 2.0, f"{shape.spec.anno_id}: near-miss {a}, {b}"
        # One representative per group plus every ungrouped part.
        representatives = [g.part_ids[0] for g in shape.groups]
        representatives += [pid for pid in shape.parts if pid not in group_of]
        near_members = [set(n.part_ids) for n in shape.near_misses]
        for a, b in itertools.combinations(representatives, 2):
            if any(a in m and b in m for m in near_members):
                continue
            closest_distinct = min(closest_distinct, score(a, b))
            assert score(a, b) > 1.0, (
                f"{shape.spec.anno_id}: {shape.parts[a].name} ({a}) and "
                f"{shape.parts[b].name} ({b}) look like copies but are in no group"
            )
    assert worst_copy < 1.0 < closest_distinct


def test_transforms_map_templates_onto_parts(shapes):
    for shape in shapes:
        for group, template in zip(shape.groups, shape.templates, strict=True):
            tolerance = shape.perturbation * _size(template.vertices)
            for pid, matrix in zip(group.part_ids, group.transforms, strict=True):
                placed = template.vertices @ matrix[:3, :3].T + matrix[:3, 3]
                part = shape.parts[pid].mesh
                assert part.vertices.shape == placed.shape
                error = np.linalg.norm(part.vertices - placed, axis=1)
                assert np.sqrt(np.mean(error**2)) < 1.5 * tolerance
                assert error.max() < 6.0 * tolerance
                # Reflected copies keep outward normals (their winding is flipped).
                assert part.signed_volume() > 0


def test_variety(shapes):
    styles = {
        category: [s.style for s in shapes if s.spec.category == category]
        for category in CATEGORIES + ("Mechanical", "Freeform")
    }
    assert {s["base"] for s in styles["Chair"]} == set(BASE_STYLES)
    assert {s["back"] for s in styles["Chair"]} == set(BACK_STYLES)
    assert any(s["arms"] for s in styles["Chair"])
    assert {s["top"] for s in styles["Table"]} == set(TOP_SHAPES)
    assert {s["style"] for s in styles["StorageFurniture"]} == set(STORAGE_STYLES)
    assert {s["style"] for s in styles["Bed"]} == set(BED_STYLES)
    assert {s["style"] for s in styles["Lamp"]} == set(LAMP_STYLES)
    assert {s["style"] for s in styles["Mechanical"]} == set(MECHANICAL_STYLES)
    # Every mechanical part repeats a feature 3 to 24 times about its axis.
    for shape in (s for s in shapes if s.spec.category == "Mechanical"):
        assert [g.kind for g in shape.groups] == ["rotation"], shape.spec.anno_id
        assert 3 <= len(shape.groups[0].part_ids) <= 24
    # Freeform styles are each covered in test_freeform.py; 16 draws show most of them.
    assert len({s["style"] for s in styles["Freeform"]}) >= 4
    assert {s["style"] for s in styles["Freeform"]} <= set(FREEFORM_STYLES)
    kinds = {g.kind for s in shapes for g in s.groups}
    assert kinds == {"translation", "rotation", "reflection", "mixed"}
    assert sum(len(s.near_misses) > 0 for s in shapes) >= 10
    assert any(len(p.pieces) > 1 for s in shapes for p in s.parts.values())
    assert all(s.groups for s in shapes), "every shape has a symmetry group"
    assert all(s.n_faces < 40_000 for s in shapes)
