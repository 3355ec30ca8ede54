"""The furniture dataset (partsym.datasets.sh3d, partsym.datasets.furniture) on small
stand-in libraries made here: the same zip layout and catalog format as Debian's
sweethome3d-furniture, a few boxes for models."""

from __future__ import annotations

import hashlib
import json
import zipfile

import numpy as np
import pytest
import trimesh

from partsym.datasets import furniture, sh3d
from partsym.datasets.index import plan_dataset
from partsym.errors import InputError
from partsym.io.partnet import index_partnet, load_partnet_shape
from partsym.workflow.keys import cache_keys

LEG = (0.1, 1.0, 0.1)


def _soup(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The same triangles with no vertex shared: what many artists' exports are."""
    triangles = mesh.vertices[mesh.faces].reshape(-1, 3)
    return trimesh.Trimesh(triangles, np.arange(len(triangles)).reshape(-1, 3), process=False)


def _table(with_debris: bool = True) -> trimesh.Trimesh:
    """A 2 x 1 x 1 table top on four legs, as a triangle soup, and a small cap on a leg."""
    pieces = [trimesh.creation.box(extents=(2.0, 0.1, 1.0), transform=_at(0, 1.05, 0))]
    for x in (-0.9, 0.9):
        for z in (-0.4, 0.4):
            pieces.append(trimesh.creation.box(extents=LEG, transform=_at(x, 0.5, z)))
    if with_debris:  # a cap under the first leg: 0.02 x 0.02 faces, far below 0.5 %
        pieces.append(
            trimesh.creation.box(extents=(0.02, 0.005, 0.02), transform=_at(-0.9, -0.0025, -0.4))
        )
    return _soup(trimesh.util.concatenate(pieces))


def _at(x: float, y: float, z: float) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, 3] = (x, y, z)
    return transform


def _obj_bytes(mesh: trimesh.Trimesh) -> bytes:
    return trimesh.exchange.obj.export_obj(mesh, include_normals=False).encode()


ENTRIES = {
    # library -> [(folder, name, catalog category, (width, height, depth) cm, rotation, mesh)]
    "BlendSwap-CC-0": [
        ("woodTable", "Oak table", "Living room", (200.0, 110.0, 100.0), None, "table"),
        ("poolTable", "Pool table", "Miscellaneous", (200.0, 110.0, 100.0), None, "table"),
        ("lamp1", "Desk lamp", "Lights", (20.0, 40.0, 20.0), None, "lamp"),
    ],
    "BlendSwap-CC-BY": [
        # Modelled Z up: the catalog's rotation turns it Y up, as Sweet Home 3D shows it.
        ("stool", "Stool", "Kitchen", (40.0, 40.0, 40.0), "1 0 0 0 0 1 0 -1 0", "stool"),
        ("bedsideTable", "Bedside table", "Bedroom", (50.0, 60.0, 40.0), None, "box"),
    ],
    "Scopia": [
        ("chair", "Chair", "Living room", (40.0, 90.0, 40.0), None, "table"),
        ("chair2", "Chair", "Living room", (40.0, 90.0, 40.0), None, "table"),
        ("chair3", "Wheelchair", "Miscellaneous", (40.0, 90.0, 40.0), None, "box"),
    ],
}


def _mesh(kind: str) -> trimesh.Trimesh:
    if kind == "table":
        return _table()
    if kind == "lamp":
        return trimesh.creation.cylinder(radius=0.5, height=2.0, sections=16)
    if kind == "stool":  # Z up: a seat on three legs along z
        seat = trimesh.creation.cylinder(
            radius=0.5, height=0.1, sections=24, transform=_at(0, 0, 1.0)
        )
        legs = [
            trimesh.creation.box(
                extents=(0.08, 0.08, 1.0), transform=_at(0.3 * np.cos(a), 0.3 * np.sin(a), 0.5)
            )
            for a in (0.0, 2.1, 4.2)
        ]
        return trimesh.util.concatenate([seat, *legs])
    return trimesh.creation.box(extents=(1.0, 1.2, 0.8))


def _write_library(directory, library, entries) -> None:
    prefix = library.lower()
    lines = [
        "# a stand-in catalog",
        f"id=SweetHome3D#{library}",
        "name=Stand-in \\u00e9 catalog",
        "",
    ]
    with zipfile.ZipFile(directory / f"{library}.sh3f", "w") as bundle:
        bundle.writestr("LICENSE.TXT", f"{library} licence text\n")
        for index, (folder, name, category, size, rotation, kind) in enumerate(entries, start=1):
            lines += [
                f"id#{index}={library}#{folder}",
                f"name#{index}={name}",
                f"category#{index}={category}",
                f"model#{index}=/{prefix}/{folder}/{folder}.obj",
                f"width#{index}={size[0]}",
                f"height#{index}={size[1]}",
                f"depth#{index}={size[2]}",
                f"creator#{index}=Artist {index}",
            ]
            if rotation:
                lines.append(f"modelRotation#{index}={rotation}")
            bundle.writestr(f"{prefix}/{folder}/{folder}.obj", _obj_bytes(_mesh(kind)))
            bundle.writestr(f"{prefix}/{folder}/{folder}.mtl", "newmtl wood\n")
            if library == "BlendSwap-CC-0":
                bundle.writestr(
                    f"{prefix}/{folder}/BLENDSWAP_LICENSE.txt", f"{name} by Artist {index}\n"
                )
        bundle.writestr(sh3d.CATALOG_FILE, "\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    directory = tmp_path_factory.mktemp("sh3d")
    for library, entries in ENTRIES.items():
        _write_library(directory, library, entries)
    # A library of the package that the dataset must not read.
    _write_library(
        directory, "KatorLegaz", [("t", "Table", "Living room", (1.0, 1.0, 1.0), None, "box")]
    )
    return directory


@pytest.fixture(scope="module")
def built(archives, tmp_path_factory):
    root = tmp_path_factory.mktemp("furniture")
    records = furniture.write_dataset(root, archive_dir=archives)
    return root, records


def test_read_properties_escapes_and_comments():
    props = sh3d.read_properties("# c\n! c\nname=A \\u00e9\\:b\nkey = v=w\nlong=a\\\n  b\n")
    assert props == {"name": "A é:b", "key": "v=w", "long": "ab"}


def test_catalog_entries(archives):
    entries = sh3d.read_catalog(archives / "BlendSwap-CC-BY.sh3f")
    assert [e.name for e in entries] == ["Stool", "Bedside table"]
    stool = entries[0]
    assert stool.library == "BlendSwap-CC-BY" and stool.index == 1
    assert stool.model == "blendswap-cc-by/stool/stool.obj"
    assert stool.size_cm == (40.0, 40.0, 40.0)
    assert stool.rotation == ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0))
    assert entries[1].rotation == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def test_catalog_errors(tmp_path, archives):
    with pytest.raises(InputError, match="sweethome3d-furniture"):
        sh3d.archive_path("Scopia", tmp_path)
    (tmp_path / "Scopia.sh3f").write_text("not a zip")
    with pytest.raises(InputError, match="not a readable furniture archive"):
        sh3d.read_catalog(tmp_path / "Scopia.sh3f")
    with zipfile.ZipFile(tmp_path / "Empty.sh3f", "w") as bundle:
        bundle.writestr("x.txt", "")
    with pytest.raises(InputError, match="no PluginFurnitureCatalog"):
        sh3d.read_catalog(tmp_path / "Empty.sh3f")
    with zipfile.ZipFile(tmp_path / "Bad.sh3f", "w") as bundle:
        bundle.writestr(sh3d.CATALOG_FILE, "id#1=a\nname#1=b\n")
    with pytest.raises(InputError, match="entry 1 lacks width#1"):
        sh3d.read_catalog(tmp_path / "Bad.sh3f")


@pytest.mark.parametrize(
    ("name", "category", "expected"),
    [
        ("Chair", "Living room", "Chair"),
        ("Winchester armchair", "Living room", "Chair"),
        ("Stool", "Kitchen", "Chair"),
        ("Coffee table", "Living room", "Table"),
        ("Desk", "Office", "Table"),
        ("Bedside table", "Bedroom", "StorageFurniture"),
        ("Glass door cabinet", "Kitchen", "StorageFurniture"),
        ("Bookcase", "Office", "StorageFurniture"),
        ("Bunk bed", "Bedroom", "Bed"),
        ("Crib", "Bedroom", "Bed"),
        ("Lamp", "Lights", "Lamp"),
        ("Street light", "Lights", "Lamp"),
        ("Stone lantern", "Exterior", None),  # a garden stone, not in Lights
        ("Pool table", "Miscellaneous", None),
        ("Table fan", "Miscellaneous", None),
        ("Wheelchair", "Miscellaneous", None),
        ("Chest freezer", "Kitchen", None),
        ("Candle", "Lights", None),
        ("Sofa", "Living room", None),
        ("Hospital bed", "Bedroom", "Bed"),
        ("Bed", "Living room", None),  # beds are Bedroom furniture
    ],
)
def test_classify(name, category, expected):
    entry = sh3d.CatalogEntry(
        "Scopia",
        1,
        "x",
        name,
        category,
        "",
        "a/b.obj",
        (1, 1, 1),
        ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    )
    assert furniture.classify(entry) == expected


def test_model_placed_rotated_and_scaled(archives):
    entry = sh3d.read_catalog(archives / "BlendSwap-CC-BY.sh3f")[0]
    model = sh3d.load_model(archives / "BlendSwap-CC-BY.sh3f", entry)
    low, high = model.vertices.min(axis=0), model.vertices.max(axis=0)
    # The stool was modelled 1.05 high along z; rotated Y up and scaled to 40 cm.
    np.testing.assert_allclose(high - low, [0.4, 0.4, 0.4], atol=0.02)
    np.testing.assert_allclose((high + low) / 2, 0.0, atol=1e-12)
    # Y up: the seat (most of the area) is at the top.
    top = model.vertices[:, 1] > high[1] - 0.05
    assert top.sum() > 20
    raw = trimesh.load(
        trimesh.util.wrap_as_stream(sh3d.read_member(archives / "BlendSwap-CC-BY.sh3f", entry.model)),
        file_type="obj", process=False, force="mesh",
    )  # fmt: skip
    assert (
        model.obj_digest
        == hashlib.sha256(
            sh3d.read_member(archives / "BlendSwap-CC-BY.sh3f", entry.model)
        ).hexdigest()
    )
    np.testing.assert_allclose(
        model.scale, 0.4 / np.ptp(raw.vertices[:, [0, 2, 1]], axis=0), rtol=1e-9
    )


def test_split_parts_soup_and_debris():
    mesh = _table()
    parts = furniture.split_parts(mesh.vertices, mesh.faces, min_share=0.005)
    assert parts.components == 6 and parts.debris == 1
    assert len(parts.part_shares) == 5
    top_area = 2 * (2.0 * 0.1 + 2.0 * 1.0 + 0.1 * 1.0)
    leg_area = 2 * (0.1 * 1.0 * 2 + 0.1 * 0.1)
    cap_area = 2 * (0.02 * 0.005 * 2 + 0.02 * 0.02)
    total = top_area + 4 * leg_area + cap_area
    np.testing.assert_allclose(parts.debris_share, cap_area / total, rtol=1e-9)
    # Part 0 the top; the cap joined the leg it touches, the other three legs alike.
    np.testing.assert_allclose(parts.part_shares[0], top_area / total, rtol=1e-9)
    legs = np.sort(parts.part_shares[1:])
    np.testing.assert_allclose(legs[:3], leg_area / total, rtol=1e-9)
    np.testing.assert_allclose(legs[3], (leg_area + cap_area) / total, rtol=1e-9)
    capped = 1 + int(np.argmax(parts.part_shares[1:]))
    centre = parts.vertices[np.unique(parts.faces[parts.face_part == capped])].mean(axis=0)
    np.testing.assert_allclose(centre[[0, 2]], [-0.9, -0.4], atol=0.01)
    # A soup of 36 triangles per box: merged into 8 vertices a box.
    assert len(parts.vertices) == 6 * 8
    # Drop the share to zero and the cap is a part of its own.
    assert len(furniture.split_parts(mesh.vertices, mesh.faces, min_share=0.0).part_shares) == 6


def test_split_parts_deterministic_under_face_order(rng):
    mesh = _table(with_debris=False)
    first = furniture.split_parts(mesh.vertices, mesh.faces)
    order = rng.permutation(len(mesh.faces))
    second = furniture.split_parts(mesh.vertices, mesh.faces[order])
    for part in range(5):
        a = first.vertices[np.unique(first.faces[first.face_part == part])]
        b = second.vertices[np.unique(second.faces[second.face_part == part])]
        np.testing.assert_allclose(np.sort(a, axis=0), np.sort(b, axis=0))


def test_split_parts_drops_degenerate_triangles():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], dtype=float)
    parts = furniture.split_parts(vertices, np.array([[0, 1, 2], [0, 1, 3]]))
    assert len(parts.faces) == 1
    with pytest.raises(InputError, match="positive area"):
        furniture.split_parts(vertices, np.array([[0, 1, 3]]))
    with pytest.raises(InputError, match="no extent"):
        furniture.split_parts(np.zeros((3, 3)), np.array([[0, 1, 2]]))


def test_plan_selects_maps_and_splits(archives):
    specs = furniture.plan(archives)
    chosen = {(s.anno_id, s.category) for s in specs}
    assert chosen == {
        ("bs0_woodtable", "Table"),
        ("bs0_lamp1", "Lamp"),
        ("bsby_stool", "Chair"),
        ("bsby_bedsidetable", "StorageFurniture"),
        ("scopia_chair", "Chair"),
        ("scopia_chair2", "Chair"),
    }  # the pool table, the wheelchair and the KatorLegaz library are left out
    assert [s.category for s in specs] == sorted(
        (s.category for s in specs), key=list(furniture.CATEGORIES).index
    )
    assert furniture.plan(archives, seed=0) == specs
    chairs = [s.split for s in specs if s.category == "Chair"]
    assert sorted(chairs) == ["test", "train", "train"]  # a third test
    with pytest.raises(InputError, match="no category"):
        furniture.plan(archives, categories=["Sofa"])


def test_split_shares_on_many_ids():
    ids = [f"m{i:03d}" for i in range(90)]
    splits = furniture._assign_splits(ids, "Chair", seed=0)
    counts = {s: sum(v == s for v in splits.values()) for s in ("train", "val", "test")}
    assert counts == {"train": 51, "val": 9, "test": 30}
    assert furniture._assign_splits(ids, "Chair", seed=1) != splits
    assert furniture._assign_splits(list(reversed(ids)), "Chair", seed=0) == splits


def test_written_layout_reads_as_partnet(built, archives):
    root, records = built
    entries = index_partnet(root)
    assert {e.sid for e in entries} == {r["anno_id"] for r in records}
    shape = load_partnet_shape(root / "data_v0" / "scopia_chair")
    assert len(shape.part_names) == 5 and shape.part_ids == [1, 2, 3, 4, 5]
    # The table mesh (2 x 1.105 x 1, its cap included) under a 40 x 90 x 40 cm catalog size: scaled
    # uniformly by the geometric mean of the three ratios, in metres.
    extent = np.array([2.0, 1.105, 1.0])
    scale = np.exp(np.mean(np.log(np.array([0.4, 0.9, 0.4]) / extent)))
    np.testing.assert_allclose(np.ptp(shape.vertices, axis=0), extent * scale, rtol=1e-5)
    record = next(r for r in records if r["anno_id"] == "scopia_chair")
    ratios = np.array([0.4, 0.9, 0.4]) / extent
    np.testing.assert_allclose(record["anisotropy"], ratios.max() / ratios.min() - 1, rtol=1e-5)
    meta = json.loads((root / "data_v0" / "scopia_chair" / "meta.json").read_text())
    assert meta == {"model_cat": "Chair", "anno_id": "scopia_chair", "model_id": "Scopia#chair"}
    hierarchy = json.loads(
        (root / "data_v0" / "scopia_chair" / "result_after_merging.json").read_text()
    )
    assert hierarchy[0]["name"] == "chair" and len(hierarchy[0]["children"]) == 5


def test_provenance_and_licences(built, archives):
    root, records = built
    record = next(r for r in records if r["anno_id"] == "bs0_woodtable")
    assert record["library"] == "BlendSwap-CC-0" and record["licence"] == "CC0-1.0"
    assert record["attribution"] == '"Oak table" by Artist 1 (BlendSwap-CC-0, CC0-1.0)'
    digest = hashlib.sha256((archives / "BlendSwap-CC-0.sh3f").read_bytes()).hexdigest()
    assert record["archive_sha256"] == digest
    assert record["parts"] == 5 and record["debris"] == 1 and record["components"] == 6
    assert record["catalog"]["model"] == "blendswap-cc-0/woodTable/woodTable.obj"
    licence = (root / "data_v0" / "bs0_woodtable" / "licence.txt").read_text()
    assert "Oak table by Artist 1" in licence and "BlendSwap-CC-0 licence text" in licence
    whole = json.loads((root / "provenance.json").read_text())
    assert whole["archives"]["BlendSwap-CC-0"] == digest and len(whole["shapes"]) == len(records)
    attribution = (root / "ATTRIBUTION.md").read_text()
    assert all(r["attribution"] in attribution for r in records)


def test_rebuild_is_byte_identical(built, archives, tmp_path):
    root, _ = built
    furniture.write_dataset(tmp_path, archive_dir=archives)
    first = sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
    second = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert first == second
    for relative in first:
        assert (root / relative).read_bytes() == (tmp_path / relative).read_bytes(), relative


def test_workflow_plan_and_data_key(archives):
    dataset = {"kind": "furniture", "root": str(archives), "categories": ["Chair", "Lamp"],
               "splits": ["train", "test"], "per_category": 6, "seed": 0}  # fmt: skip
    planned = plan_dataset(dataset)
    assert {p.sid for p in planned} == {"bsby_stool", "scopia_chair", "scopia_chair2", "bs0_lamp1"}
    assert all(p.split in ("train", "test") for p in planned)
    from partsym.config import with_defaults

    synthetic = with_defaults({})
    real = with_defaults({"dataset": dataset})
    assert cache_keys(real)["data"] != cache_keys(synthetic)["data"]
    # The builder's constants are in the key: a new builder version moves it.
    before = cache_keys(real)["data"]
    furniture.BUILD_PARAMS["version"] += 1
    try:
        assert cache_keys(real)["data"] != before
    finally:
        furniture.BUILD_PARAMS["version"] -= 1


@pytest.mark.slow
def test_workflow_builds_and_annotates_the_furniture(archives, tmp_path, snakemake_command):
    """The dataset stage builds the set into the cache; delta_sym comes from the gap."""
    import subprocess

    import pandas as pd
    import yaml

    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(
        yaml.safe_dump(
            {
                "run": "fx",
                "dataset": {"kind": "furniture", "root": str(archives), "categories": ["Chair"]},
                # the default 4096 points a part: at 512 the copies' resampling floor
                # lies above the gap the rule finds
                "icp": {"restarts": 8},
            }
        )
    )
    command = snakemake_command(tmp_path, "results/fx/annotate_chair.csv", configfile=overlay)
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    (index,) = tmp_path.glob("results/cache/data/*/index.parquet")
    table = pd.read_parquet(index)
    assert sorted(table["sid"]) == ["bsby_stool", "scopia_chair", "scopia_chair2"]
    assert dict(zip(table["sid"], table["n_parts"], strict=True)) == {
        "bsby_stool": 4, "scopia_chair": 5, "scopia_chair2": 5,
    }  # fmt: skip
    root = index.parent / "root"
    assert (root / "ATTRIBUTION.md").exists() and (
        root / "data_v0/scopia_chair/licence.txt"
    ).exists()
    (choice,) = tmp_path.glob("results/cache/gt/*/delta/chair.json")
    record = json.loads(choice.read_text())
    assert record["source"] == "gap" and record["shapes"] == 2
    annotate = pd.read_csv(tmp_path / "results/fx/annotate_chair.csv").set_index("sid")
    assert (annotate["status"] == "ok").all()
    # The legs are the groups: three of the stool, four of each table-like chair.
    groups = {
        sid: json.loads(next(tmp_path.glob(f"results/cache/gt/*/{sid}.json")).read_text())["groups"]
        for sid in table["sid"]
    }
    assert groups == {
        "bsby_stool": [[1, 2, 3]],
        "scopia_chair": [[1, 2, 3, 4]],
        "scopia_chair2": [[1, 2, 3, 4]],
    }
