"""Mesh views of detections: the software renderer, the mesh preview PNG, and the
HTML viewer, the last opened in a real headless browser (chromium) when there is one.
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from partsym.report.preview import class_palette, write_mesh_preview
from partsym.report.render import AMBIENT, DIFFUSE, LIGHT, rasterise, render_views
from partsym.report.viewer import PANEL_PX, cluster_decimate, write_viewer


def hue_count(rgb: np.ndarray, colour, *, cosine: float = 0.9995) -> int:
    """Pixels of the colour's hue at any brightness: shading scales a colour, so a
    shaded pixel stays parallel to it in RGB (grey and white are far from every hue)."""
    pixels = rgb.reshape(-1, 3).astype(np.float64)
    target = np.asarray(colour, dtype=np.float64)
    norms = np.linalg.norm(pixels, axis=1) * np.linalg.norm(target)
    similar = pixels @ target > cosine * np.maximum(norms, 1e-9)
    return int((similar & (pixels.max(axis=1) > 40)).sum())


def exact_count(rgb: np.ndarray, colour) -> int:
    return int((np.abs(rgb.astype(int) - np.asarray(colour, dtype=int)).max(axis=-1) <= 2).sum())


def quadrant_labels_of(points: np.ndarray) -> np.ndarray:
    """Two symmetries: 0 = left/right halves (regions 0, 1), 1 = four quadrants
    (regions 0 .. 3), by the signs of x and y."""
    right, up = points[:, 0] > 0, points[:, 1] > 0
    return np.stack([right.astype(int), right.astype(int) + 2 * up.astype(int)])


def quadrant_labels(mesh: trimesh.Trimesh) -> np.ndarray:
    """:func:`quadrant_labels_of` the face centres."""
    return quadrant_labels_of(mesh.triangles_center)


# ------------------------------------------------------------------ renderer
def test_rasterise_keeps_the_nearest_face_and_covers_its_area():
    # Two overlapping squares (two triangles each); the second is nearer.
    square = np.array([[2.0, 2.0], [18.0, 2.0], [18.0, 18.0], [2.0, 18.0]])
    screen = np.vstack([np.c_[square, np.full(4, 5.0)], np.c_[square + 6.0, np.full(4, 1.0)]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    for order in (np.arange(4), np.arange(4)[::-1]):  # the result must not depend on it
        face = rasterise(screen, faces[order], 30, 30)
        seen = np.where(face >= 0, order[face], -1)  # back to indices into ``faces``
        assert (seen >= 2).sum() == 16 * 16  # the near square, whole
        assert (seen >= 0).sum() == 2 * 16 * 16 - 10 * 10  # the far one, less the overlap
        assert seen[10, 10] >= 2 and seen[4, 4] in (0, 1) and seen[0, 0] == -1


def test_render_views_fit_and_shade_a_box():
    box = trimesh.creation.box((2.0, 1.0, 0.5))
    views = render_views(box.vertices, box.faces, ("front", "top", "oblique"), size=100)
    for view in views:
        seen = view.face >= 0
        assert view.face.shape == (200, 200) and 0 < seen.mean() < 0.9
        rows, columns = np.flatnonzero(seen.any(axis=1)), np.flatnonzero(seen.any(axis=0))
        # centred, inside the 4 % margin
        assert rows.min() >= 8 and columns.min() >= 8 and rows.max() < 192 and columns.max() < 192
        assert abs((rows.min() + rows.max()) / 2 - 99.5) <= 1.5
    front = views[0]
    # the front view sees only the two faces pointing to +z, lit at AMBIENT + DIFFUSE * LIGHT_z
    facing = np.unique(front.face[front.face >= 0])
    assert np.allclose(box.face_normals[facing], [0, 0, 1])
    assert np.allclose(front.shade[facing], AMBIENT + DIFFUSE * LIGHT[2])
    image = front.image(np.full((len(box.faces), 3), 200, dtype=np.uint8))
    assert (
        image.shape == (100, 100, 3)
        and image[50, 50].tolist() == [round(200 * (AMBIENT + DIFFUSE * LIGHT[2]))] * 3
    )
    assert image[0, 0].tolist() == [255, 255, 255]


def test_mesh_preview_rows_legend_and_colours(tmp_path, read_png):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    labels = quadrant_labels(sphere)
    labels = np.concatenate([labels] * 4)  # 8 symmetries: only 6 rows are drawn
    path = tmp_path / "preview.png"
    write_mesh_preview(path, sphere.vertices, sphere.faces, labels, panel=200, max_rows=6)
    preview = read_png(path)
    row = 200 + 26  # a view and its title line
    assert preview.size == (3 * 200 + 250, 6 * row + 22)  # + the line saying 6 of 8
    palette = class_palette(4)
    for k in range(6):
        views = preview.rgb[k * row : (k + 1) * row, : 3 * 200]
        counts = [hue_count(views, palette[1 + 2 * r]) for r in range(4)]
        if k % 2 == 0:  # left/right: blue and red only
            assert min(counts[:2]) > 2000 and max(counts[2:]) < 50, (k, counts)
        else:
            assert min(counts) > 800, (k, counts)
        # the legend shows the dark shade of every region in the row
        legend = preview.rgb[k * row : (k + 1) * row, 3 * 200 :]
        present = [exact_count(legend, palette[1 + 2 * r]) for r in range(4)]
        assert all(p > 20 for p in present[: 2 if k % 2 == 0 else 4]), (k, present)


def test_cluster_decimate_bounds_faces_and_keeps_the_surface():
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20480 faces
    vertices, faces, kept = cluster_decimate(sphere.vertices, sphere.faces, 3000)
    assert len(faces) <= 3000 and len(faces) > 1000
    assert len(kept) == len(faces) and len(np.unique(kept)) == len(kept)
    assert kept.max() < len(sphere.faces) and faces.max() == len(vertices) - 1
    area = trimesh.Trimesh(vertices, faces, process=False).area
    assert abs(area / sphere.area - 1) < 0.1
    same = cluster_decimate(sphere.vertices, sphere.faces, 10**6)
    assert len(same[1]) == len(sphere.faces)


def test_viewer_is_one_self_contained_file(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    labels = quadrant_labels(sphere)
    path = tmp_path / "index.html"
    write_viewer(path, sphere.vertices, sphere.faces, labels, titles=["halves", "</script> x"],
                 title="sphere <&>", max_faces=500)  # fmt: skip
    page = path.read_text()
    assert "<script src" not in page and "http" not in page.replace("http-equiv", "")
    assert "<title>sphere &lt;&amp;&gt; - partsym</title>" in page
    data = json.loads(page.split('type="application/json">')[1].split("</script>")[0])
    assert data["kind"] == "mesh" and data["count"] <= 500 and "decimated" in data["note"]
    faces = np.frombuffer(base64.b64decode(data["faces"]), dtype="<u4").reshape(-1, 3)
    positions = np.frombuffer(base64.b64decode(data["positions"]), dtype="<f4").reshape(-1, 3)
    assert len(faces) == data["count"] and faces.max() < len(positions)
    assert np.abs(np.linalg.norm(positions, axis=1).max() - 1) < 1e-5  # the unit ball
    assert [s["title"] for s in data["symmetries"]] == ["halves", "</script> x"]
    for symmetry, count in zip(data["symmetries"], (2, 4), strict=True):
        classes = np.frombuffer(base64.b64decode(symmetry["classes"]), dtype=np.uint8)
        assert len(classes) == len(faces) and set(np.unique(classes)) == {
            1 + 2 * r for r in range(count)
        }
        assert symmetry["palette"] == class_palette(count).tolist()


# ------------------------------------------------------------------ browser
def _screenshot(chromium: str, page, shot, tmp_path) -> np.ndarray:
    command = [
        chromium, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=angle",
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
        f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
        "--window-size=800,600", page,
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert shot.exists(), (
        f"chromium wrote no screenshot (exit {result.returncode}): {result.stderr[-2000:]}"
    )
    from PIL import Image

    with Image.open(shot) as image:
        return np.asarray(image.convert("RGB"))


@pytest.mark.skipif(
    shutil.which("chromium") is None,
    reason="chromium not installed (Debian: scripts/system-deps.sh --viewer)",
)
def test_viewer_draws_the_chosen_symmetry_in_chromium(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=4)
    labels = quadrant_labels(sphere)
    path = tmp_path / "index.html"
    write_viewer(path, sphere.vertices, sphere.faces, labels, titles=["halves", "quadrants"])
    palette = class_palette(4)
    chromium = shutil.which("chromium")
    counts = {}
    for name, suffix in (("default", ""), ("quadrants", "#symmetry=1")):
        rgb = _screenshot(chromium, path.as_uri() + suffix, tmp_path / f"{name}.png", tmp_path)
        canvas = rgb[:, PANEL_PX + 2 :]  # right of the side panel (its legend has swatches)
        assert (np.abs(canvas.astype(int) - 255).max(axis=-1) > 10).mean() > 0.1, "blank canvas"
        counts[name] = [hue_count(canvas, palette[1 + 2 * r]) for r in range(4)]
    # A point cloud (point-file input): its points, coloured per point, unlit.
    points = trimesh.sample.sample_surface(sphere, 20000, seed=0)[0]
    cloud_path = tmp_path / "points.html"
    write_viewer(cloud_path, points, None, quadrant_labels_of(points)[:1], titles=["halves"])
    rgb = _screenshot(chromium, cloud_path.as_uri(), tmp_path / "points.png", tmp_path)
    counts["points"] = [hue_count(rgb[:, PANEL_PX + 2 :], palette[1 + 2 * r]) for r in range(4)]
    # shown by default: symmetry 0, the halves (blue, red); green and purple only in 1
    assert min(counts["default"][:2]) > 3000 and max(counts["default"][2:]) < 50, counts
    assert min(counts["quadrants"]) > 1500, counts
    assert min(counts["points"][:2]) > 1000 and max(counts["points"][2:]) < 50, counts
