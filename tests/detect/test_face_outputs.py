"""Outputs on the user's mesh: per-face labels, coloured PLY and GLB, the mesh
preview and the viewer, as ``write_detection`` writes them.

The scene: two boxes side by side (x < 0 and x > 0), finely triangulated, with one
hand-made symmetry whose regions are the cloud points of each box, so every face
has a known label.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from partsym.detect.detector import Detection, Symmetry
from partsym.detect.grow import Growth
from partsym.detect.output import (
    NO_VOTE,
    face_labels,
    regions_without_faces,
    vote_face_labels,
    write_detection,
)
from partsym.geometry.cloud import sample_shape
from partsym.icp.align import Alignment
from partsym.io.mesh import shape_from_arrays
from partsym.report.preview import class_palette, colour_classes, legend_entries, region_colours


def two_boxes(subdivisions: int = 4):
    first = trimesh.creation.box((0.8, 0.6, 0.4))
    first.apply_translation((-0.7, 0.0, 0.0))
    second = first.copy()
    second.apply_translation((1.4, 0.0, 0.0))
    mesh = trimesh.util.concatenate([first, second])
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    # the shape in input units far from the unit ball: outputs must undo the normalisation
    return shape_from_arrays(mesh.vertices * 10.0 + 5.0, mesh.faces, source="two_boxes.obj")


def translation(shift) -> Alignment:
    return Alignment(
        distance=0.001,
        matrix=np.eye(3),
        reflection=False,
        translation=np.asarray(shift, dtype=np.float64),
        scale=1.0,
        normalized_translation=np.asarray(shift, dtype=np.float64),
        centre_a=np.zeros(3),
        centre_b=np.asarray(shift, dtype=np.float64),
        scale_a=1.0,
        scale_b=1.0,
    )


def hand_detection(shape, *, n_points: int = 3000, grown_left: bool = False) -> Detection:
    """A Detection with one symmetry: region 0 = points of the left box, 1 = the right
    box (``grown_left``: region 0 only the left box's bottom half, grown to the box)."""
    cloud = sample_shape(shape, n_points, 16, seed=0)
    left = np.flatnonzero(cloud.points[:, 0] < 0)
    right = np.flatnonzero(cloud.points[:, 0] >= 0)
    regions = [left, right]
    growth = None
    if grown_left:
        regions = [left[cloud.points[left, 1] < 0], right]
        growth = Growth(
            regions=[left, right],
            step=1,
            delta_d=0.1,
            d_geo_max=0.1,
            steps=2,
            evaluated=np.array([0, 1]),
            curve=np.array([0.001, 0.002]),
            complete=np.array([True, True]),
            pairwise=np.array([[0.0, 0.002], [0.002, 0.0]]),
        )
    symmetry = Symmetry(
        regions=regions,
        pairwise=np.array([[0.0, 0.001], [0.001, 0.0]]),
        alignments=[translation((1.4, 0.0, 0.0))],
        clusters=[0],
        growth=growth,
    )
    return Detection(
        cloud=cloud,
        patches=SimpleNamespace(sizes=(256,), method="geodesic"),
        features=np.zeros((16, 2), dtype=np.float32),
        labels=np.zeros(16, dtype=np.int64),
        symmetries=[symmetry],
        counts={},
        params={},
        model={"name": "hand-made"},
        shape=shape,
    )


@pytest.fixture(scope="module")
def shape():
    return two_boxes()


def face_side(shape) -> np.ndarray:
    """0 for faces of the left box, 1 for the right one."""
    return (shape.vertices[shape.faces].mean(axis=1)[:, 0] > 5.0).astype(np.int64)


# ------------------------------------------------------------------ voting
def test_vote_is_the_majority_with_ties_to_regions():
    point_face = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2, -1])
    point_label = np.array([1, 1, -1, -1, 0, 2, 0, 2, 0, 5])
    votes = vote_face_labels(point_face, point_label, 4)
    # face 0: 1 beats -1; face 1: a tie goes to the region; face 2: a tie goes to
    # the lower region; face 3: no point; the point without a face is ignored
    assert votes.tolist() == [1, 0, 0, NO_VOTE]
    with pytest.raises(ValueError):
        vote_face_labels(point_face[:3], point_label, 4)


def test_face_labels_follow_the_regions(shape):
    detection = hand_detection(shape)
    found = face_labels(detection)
    n_faces = len(shape.faces)
    assert found.labels.shape == (1, n_faces) and found.labels.dtype == np.int16
    assert np.array_equal(found.labels[0], face_side(shape))
    assert found.detected.all()
    # 3000 points on 6144 faces: many faces got no point and took the nearest one's label
    assert 0 < found.voted.sum() < n_faces


def test_face_labels_mark_grown_faces_light(shape):
    found = face_labels(hand_detection(shape, grown_left=True))
    side = face_side(shape)
    assert np.array_equal(found.labels[0], side)  # grown regions give the labels
    height = shape.vertices[shape.faces].mean(axis=1)[:, 1] - 5.0
    left_top, left_bottom = (side == 0) & (height > 1.0), (side == 0) & (height < -1.0)
    assert not found.detected[0, left_top].any()  # only grown: light
    assert found.detected[0, left_bottom].all() and found.detected[0, side == 1].all()


def test_face_labels_need_a_mesh(shape):
    detection = hand_detection(shape)
    detection.shape = None
    with pytest.raises(ValueError, match="input mesh"):
        face_labels(detection)
    detection.shape = two_boxes(subdivisions=0)  # 24 faces: not the mesh sampled
    with pytest.raises(ValueError, match="not sampled from this mesh"):
        face_labels(detection)


# ------------------------------------------------------------------ files
def test_write_detection_mesh_outputs(shape, tmp_path, read_png):
    detection = hand_detection(shape, grown_left=True)
    (tmp_path / "symmetry_7.glb").write_bytes(b"stale")
    written = write_detection(detection, tmp_path)
    names = [p.name for p in written]
    assert names == [
        "symmetries.json", "cloud.ply", "face_labels.npz", "symmetry_0.ply",
        "symmetry_0_mesh.ply", "symmetry_0.glb", "preview.png", "index.html",
    ]  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)  # stale file gone
    found = face_labels(detection)
    side = face_side(shape)
    n_faces = len(shape.faces)

    record = json.loads((tmp_path / "symmetries.json").read_text())
    assert record["input"]["mesh"] == {
        "n_vertices": len(shape.vertices), "n_faces": n_faces, "face_labels": "face_labels.npz"
    }  # fmt: skip

    with np.load(tmp_path / "face_labels.npz", allow_pickle=False) as archive:
        assert np.array_equal(archive["labels"], found.labels)
        assert np.array_equal(archive["detected"], found.detected)
        assert np.array_equal(archive["voted"], found.voted)
        assert archive["symmetry"].tolist() == [0]
        assert np.allclose(archive["vertices"], shape.vertices)
        assert np.array_equal(archive["faces"], shape.faces)
        meta = json.loads(str(archive["meta"]))
    assert meta["format"] == "partsym.face_labels" and meta["n_faces"] == n_faces

    # The coloured PLY: the input mesh in input units, a colour and a label per face.
    palette = class_palette(2)
    classes = np.where(found.detected[0], 1, 2) + 2 * found.labels[0]
    mesh = trimesh.load(tmp_path / "symmetry_0_mesh.ply", process=False)
    assert len(mesh.faces) == n_faces
    assert np.allclose(mesh.vertices, shape.vertices, atol=1e-4)
    assert np.array_equal(mesh.visual.face_colors[:, :3], palette[classes])
    assert np.array_equal(mesh.metadata["_ply_raw"]["face"]["data"]["label"], side)

    # The GLB: one node per colour class, materials in linear colour (glTF).
    scene = trimesh.load(tmp_path / "symmetry_0.glb")
    assert sum(len(g.faces) for g in scene.geometry.values()) == n_faces
    expected = {"region_0": 1, "region_0_grown": 2, "region_1": 3}
    assert set(scene.geometry) == set(expected)
    for name, value in expected.items():
        part = scene.geometry[name]
        assert len(part.faces) == int((classes == value).sum())
        srgb = palette[value] / 255.0
        linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
        assert np.abs(part.visual.material.baseColorFactor[:3] - linear * 255).max() <= 1
    # in input units: the right box lies at x > 5 there
    assert scene.geometry["region_1"].bounds[0, 0] > 5.0
    assert np.allclose(scene.bounds, [shape.vertices.min(axis=0), shape.vertices.max(axis=0)])

    # The preview: region 0 blue and region 1 red on the shaded mesh.
    preview = read_png(tmp_path / "preview.png")
    red, green, blue = (preview.rgb[..., c].astype(int) for c in range(3))
    assert ((blue - red) > 40).sum() > 2000 and ((red - blue) > 40).sum() > 2000

    page = (tmp_path / "index.html").read_text()
    assert "<script src" not in page and "http://" not in page and "https://" not in page


def test_a_region_without_faces_is_left_out_of_the_mesh_outputs(shape, tmp_path, read_png):
    # three regions: the left box, five of its points (which region 0 keeps: a point
    # in several regions keeps the first) and the right box; no face takes region 1
    base = hand_detection(shape)
    left, right = base.symmetries[0].regions
    base.symmetries[0] = Symmetry(
        regions=[left, left[:5], right],
        pairwise=np.full((3, 3), 0.001) * (1 - np.eye(3)),
        alignments=[translation((0.0, 0.0, 0.0)), translation((1.4, 0.0, 0.0))],
        clusters=[0],
    )
    found = face_labels(base)
    assert np.array_equal(found.labels[0], 2 * face_side(shape))  # regions keep their index
    assert regions_without_faces(found.labels, [3]) == [[1]]
    assert regions_without_faces(face_labels(hand_detection(shape)).labels, [2]) == [[]]
    write_detection(base, tmp_path)

    record = json.loads((tmp_path / "symmetries.json").read_text())
    assert record["symmetries"][0]["regions_without_faces"] == [1]
    assert record["counts"]["regions_without_faces"] == 1
    assert len(record["symmetries"][0]["regions"]) == 3  # the JSON keeps every region
    with np.load(tmp_path / "face_labels.npz", allow_pickle=False) as archive:
        assert sorted(np.unique(archive["labels"]).tolist()) == [0, 2]

    # the viewer's legend lists regions 0 and 2, each with its faces; the title says why
    page = (tmp_path / "index.html").read_text()
    data = json.loads(page.split('type="application/json">')[1].split("</script>")[0])
    (viewed,) = data["symmetries"]
    texts = [entry["text"] for entry in viewed["legend"]]
    assert [t.split(" (")[0] for t in texts] == ["region 0", "region 2", "no region"]
    assert "0 faces" not in " ".join(texts[:2])
    assert viewed["title"].startswith("symmetry 0: 3 regions (1 without faces)")

    # the preview's legend: region 2's swatch (its own colour), none for region 1
    palette = class_palette(3)
    legend = read_png(tmp_path / "preview.png").rgb[:, 3 * 300 :]
    swatches = [
        int((np.abs(legend.astype(int) - palette[1 + 2 * r].astype(int)).max(axis=-1) <= 2).sum())
        for r in range(3)
    ]
    assert swatches[0] > 20 and swatches[2] > 20 and swatches[1] == 0, swatches


def test_regions_without_faces_of_no_symmetry_or_every_face_taken():
    from partsym.detect.output import regions_without_faces

    assert regions_without_faces(np.zeros((0, 12), dtype=np.int16), []) == []
    labels = np.array([[0, 0, 2, -1], [1, 0, 1, 1]], dtype=np.int16)
    assert regions_without_faces(labels, [3, 2]) == [[1], []]


def test_legend_can_leave_out_empty_regions():
    classes = colour_classes(np.array([0, 0, 2, 2, -1]))
    texts = [text for text, _ in legend_entries(3, classes)]
    assert texts == ["region 0 (2 faces)", "region 1 (0 faces)", "region 2 (2 faces)",
                     "no region (1 faces)"]  # fmt: skip
    texts = [text for text, _ in legend_entries(3, classes, drop_empty=True, max_regions=1)]
    assert texts == ["region 0 (2 faces)", "... and 1 more regions", "no region (1 faces)"]


def test_point_input_keeps_the_cloud_outputs(shape, tmp_path, read_png):
    detection = hand_detection(shape)
    points = shape_from_arrays(detection.cloud.to_input_units(), source="points.xyz")
    detection.shape = points
    (tmp_path / "face_labels.npz").write_bytes(b"stale")
    (tmp_path / "symmetry_0_mesh.ply").write_bytes(b"stale")
    written = write_detection(detection, tmp_path)
    names = [p.name for p in written]
    assert names == ["symmetries.json", "cloud.ply", "symmetry_0.ply", "preview.png", "index.html"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)
    record = json.loads((tmp_path / "symmetries.json").read_text())
    assert record["input"]["mesh"] is None
    # no mesh outputs: no region is left out of them
    assert record["symmetries"][0]["regions_without_faces"] is None
    assert record["counts"]["regions_without_faces"] is None
    cloud = trimesh.load(tmp_path / "symmetry_0.ply", process=False)
    assert len(cloud.vertices) == len(detection.cloud)
    colours, _ = region_colours(len(detection.cloud), detection.symmetries[0].regions)
    assert np.array_equal(np.asarray(cloud.colors)[:, :3], colours)
    preview = read_png(tmp_path / "preview.png")  # the scatter fallback: one panel
    assert preview.size == (320, 320)
    page = (tmp_path / "index.html").read_text()
    data = json.loads(page.split('type="application/json">')[1].split("</script>")[0])
    assert data["kind"] == "points" and data["count"] == len(detection.cloud)


def test_preview_titles_name_the_group():
    from partsym.detect.output import _title

    record = {"id": 0, "regions": [[0], [1]], "max_d_icp": 0.003,
              "group": {"kind": "dihedral", "name": "dihedral D2"}}  # fmt: skip
    assert _title(record) == "symmetry 0: 2 regions, dihedral D2, max d_ICP 0.0030"
    record["group"] = None  # a record written without its cloud names no group
    assert _title(record) == "symmetry 0: 2 regions, max d_ICP 0.0030"
