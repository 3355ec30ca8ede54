"""The files of ``partsym detect``: :func:`write_detection`.

Writes one :class:`~partsym.detect.detector.Detection` into a folder:

* ``symmetries.json`` (:func:`partsym.detect.records.detection_record`);
* ``cloud.ply``: the normalised cloud with normals and part labels;
* ``symmetry_K.ply`` per symmetry: the cloud coloured by region, with an
  ``int label`` (region index, -1 outside);
* for mesh input, ``face_labels.npz`` (:func:`face_labels`: the region of every
  input face per symmetry, with the mesh), and per symmetry
  ``symmetry_K_mesh.ply`` (the input mesh in its own coordinates, face colours
  and an ``int label`` per face) and ``symmetry_K.glb`` (the same mesh as one
  node per region, each with its colour as a material);
* ``preview.png``: the shaded mesh from three views, one row per symmetry
  (:func:`partsym.report.preview.write_mesh_preview`; point input: the cloud as
  a scatter, one panel per symmetry);
* ``index.html``: a self-contained WebGL viewer of the mesh (or cloud) with one
  toggle per symmetry (:func:`partsym.report.viewer.write_viewer`).

Colours are those of :mod:`partsym.report.preview`: a hue per region, dark where
detected, light where growing added, grey outside. **Every region in the mesh
outputs covers a face**: a region that no face takes as its label (its points
are a minority on every face they lie on; :func:`regions_without_faces`) is left
out of the legends of ``preview.png`` and ``index.html`` and is in no face's
label; the other regions keep their indices and colours (no renumbering: a face
label is the region's index in ``symmetries.json`` and ``symmetry_K.ply``).
``symmetries.json`` lists such regions per symmetry (``regions_without_faces``,
``null`` for point input) and counts them (``counts.regions_without_faces``).

Per-symmetry files left by an earlier run (and ``face_labels.npz`` when the input
has no faces) are removed, so the folder always describes one detection. A write
that fails part way removes the files it had written
(:func:`partsym.io.store.output_files`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partsym.detect.detector import Detection
from partsym.detect.records import detection_record

__all__ = [
    "FACE_LABELS_FORMAT",
    "FaceLabels",
    "face_labels",
    "regions_without_faces",
    "vote_face_labels",
    "write_detection",
]

FACE_LABELS_FORMAT = "partsym.face_labels"


#: Symmetries drawn in ``preview.png`` for mesh input (one row each).
PREVIEW_ROWS = 6
#: Marks a face without sampled points in :func:`vote_face_labels`.
NO_VOTE = -2


@dataclass
class FaceLabels:
    """The region of every input face, per symmetry.

    Attributes
    ----------
    labels : (K, f) int16
        Region index of each face for symmetry ``k``, ``-1`` outside every
        region; from the grown regions where the symmetry was grown.
    detected : (K, f) bool
        Whether the face lies in its region as detected (True), or only in what
        growing added (False); False outside.
    voted : (f,) bool
        Faces on which the cloud has points (labelled by their majority); the
        others took the label of the cloud point nearest their centroid.
    """

    labels: np.ndarray
    detected: np.ndarray
    voted: np.ndarray


def vote_face_labels(point_face: np.ndarray, point_labels: np.ndarray, n_faces: int) -> np.ndarray:
    """Majority label of the points on each face.

    Parameters
    ----------
    point_face : (n,) int
        Source face of each point, ``-1`` for none.
    point_labels : (n,) int
        Label of each point, ``>= -1``.
    n_faces : int

    Returns
    -------
    (n_faces,) int64
        The most frequent label on each face; on a tie a region (``>= 0``) wins
        over ``-1`` (a face half inside a region belongs to it) and the lower
        region over the higher; :data:`NO_VOTE` for faces without points.
    """
    point_face = np.asarray(point_face, dtype=np.int64)
    point_labels = np.asarray(point_labels, dtype=np.int64)
    if point_face.shape != point_labels.shape or point_face.ndim != 1:
        raise ValueError(f"point_face {point_face.shape} and point_labels {point_labels.shape}")
    out = np.full(n_faces, NO_VOTE, dtype=np.int64)
    valid = point_face >= 0
    if not valid.any():
        return out
    face, label = point_face[valid], point_labels[valid]
    if face.max() >= n_faces or label.min() < -1:
        raise ValueError("point faces must be < n_faces and labels >= -1")
    span = int(label.max()) + 2
    keys, counts = np.unique(face * span + (label + 1), return_counts=True)
    face, label = keys // span, keys % span - 1
    priority = np.where(label >= 0, label, span)  # outside loses ties
    order = np.lexsort((priority, -counts, face))
    face, label = face[order], label[order]
    first = np.ones(len(face), dtype=bool)
    first[1:] = face[1:] != face[:-1]
    out[face[first]] = label[first]
    return out


def face_labels(detection: Detection) -> FaceLabels:
    """Label every face of the input mesh with its region, per symmetry.

    A face's label is the majority label of the cloud points sampled on it
    (:func:`vote_face_labels`); a face with no point (most faces of a mesh finer
    than the cloud) takes the label of the cloud point nearest its centroid, in
    the cloud's normalised frame. Point labels are those of ``symmetry_K.ply``
    (:func:`partsym.report.preview.region_colours`: the grown regions where
    growth exists, a point in several regions keeps the first).

    Parameters
    ----------
    detection : Detection
        With the input mesh (``detection.shape``, as :func:`detect` sets it).

    Returns
    -------
    FaceLabels

    Raises
    ------
    ValueError
        The detection has no mesh, or its cloud was not sampled from it.
    """
    from scipy.spatial import cKDTree

    from partsym.report.preview import region_colours

    shape, cloud = detection.shape, detection.cloud
    if shape is None or shape.faces is None:
        raise ValueError("face labels need the input mesh (detection.shape with faces)")
    faces = np.asarray(shape.faces, dtype=np.int64)
    n_faces, n_points = len(faces), len(cloud)
    point_face = np.asarray(cloud.face, dtype=np.int64)
    if point_face.shape != (n_points,) or point_face.min() < 0 or point_face.max() >= n_faces:
        raise ValueError(f"the cloud was not sampled from this mesh of {n_faces} faces")
    voted = np.zeros(n_faces, dtype=bool)
    voted[point_face] = True
    missing = np.flatnonzero(~voted)
    nearest = np.empty(0, dtype=np.int64)
    if missing.size:
        centroids = np.asarray(shape.vertices, dtype=np.float64)[faces[missing]].mean(axis=1)
        local = (centroids - cloud.centre) / cloud.scale
        nearest = cKDTree(np.asarray(cloud.points, dtype=np.float64)).query(local)[1]
    symmetries = detection.symmetries
    labels = np.full((len(symmetries), n_faces), -1, dtype=np.int16)
    detected = np.zeros((len(symmetries), n_faces), dtype=bool)
    for k, symmetry in enumerate(symmetries):
        if len(symmetry.regions) > np.iinfo(np.int16).max:
            raise ValueError(f"symmetry {k} has too many regions for int16 labels")
        grown = symmetry.growth.regions if symmetry.growth is not None else None
        point_label = region_colours(n_points, symmetry.regions, grown)[1].astype(np.int64)
        point_detected = region_colours(n_points, symmetry.regions)[1].astype(np.int64)
        label = vote_face_labels(point_face, point_label, n_faces)
        # the face is dark when the detected region alone also wins its vote
        inside = vote_face_labels(point_face, point_detected, n_faces)
        label[missing] = point_label[nearest]
        inside[missing] = point_detected[nearest]
        labels[k] = label
        detected[k] = (label >= 0) & (inside == label)
    return FaceLabels(labels=labels, detected=detected, voted=voted)


def regions_without_faces(labels: np.ndarray, n_regions: Sequence[int]) -> list[list[int]]:
    """Per symmetry, the regions that no face took as its label.

    Parameters
    ----------
    labels : (K, f) int
        :attr:`FaceLabels.labels`.
    n_regions : sequence of int
        Regions of each symmetry (``len(symmetry.regions)``).

    Returns
    -------
    list of list of int
        Per symmetry, the indices (increasing) of its regions without a face: a
        region whose points are outvoted on every face they lie on (on a cube of
        12 triangles, a region of a few points), or one without points.
    """
    if not len(n_regions):
        return []
    labels = np.asarray(labels).reshape(len(n_regions), -1)
    return [
        np.setdiff1d(np.arange(int(n)), row).astype(int).tolist()
        for row, n in zip(labels, n_regions, strict=True)
    ]


def _write_face_labels(path: Path, found: FaceLabels, detection: Detection) -> None:
    """``face_labels.npz``: the labels with the mesh they index (docs/detect.md)."""
    from partsym.io.store import atomic_path

    shape = detection.shape
    meta = {
        "format": FACE_LABELS_FORMAT,
        "version": 1,
        "source": shape.source,
        "n_vertices": int(len(shape.vertices)),
        "n_faces": int(len(shape.faces)),
        "n_symmetries": int(len(found.labels)),
    }
    arrays = {
        "labels": found.labels,
        "detected": found.detected,
        "voted": found.voted,
        "symmetry": np.arange(len(found.labels), dtype=np.int32),
        "vertices": np.asarray(shape.vertices, dtype=np.float64),
        "faces": np.asarray(shape.faces, dtype=np.int64),
        # a 0-d unicode array: readable with allow_pickle=False
        "meta": np.array(json.dumps(meta, sort_keys=True)),
    }
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, allow_pickle=False, **arrays)


def _srgb_to_linear(colours: np.ndarray) -> np.ndarray:
    """sRGB uint8 to linear uint8: glTF's baseColorFactor is linear, so viewers
    show the palette's own colours only when it is converted."""
    c = np.asarray(colours, dtype=np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(linear * 255.0).astype(np.uint8)


def _write_mesh_files(
    stem: Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    classes: np.ndarray,
    palette: np.ndarray,
    labels: np.ndarray,
    written: list[Path],
) -> None:
    """``{stem}_mesh.ply`` (face colours and labels) and ``{stem}.glb`` (a node per class).

    Each is appended to ``written`` once it is in place.
    """
    import trimesh
    from trimesh.visual.material import PBRMaterial

    from partsym.io.store import atomic_path

    rgba = np.column_stack([palette[classes], np.full(len(faces), 255, dtype=np.uint8)])
    mesh = trimesh.Trimesh(vertices, faces, face_colors=rgba, process=False, validate=False)
    mesh.face_attributes["label"] = np.asarray(labels, dtype=np.int32)
    ply = stem.with_name(f"{stem.name}_mesh.ply")
    encoded = mesh.export(file_type="ply", encoding="binary")
    assert isinstance(encoded, bytes)  # binary PLY
    with atomic_path(ply) as tmp:
        tmp.write_bytes(encoded)
    written.append(ply)
    plain = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    scene = trimesh.Scene()
    for value in np.unique(classes):
        # node names: region_K (detected), region_K_grown (added by growing), outside
        name = "outside" if value == 0 else f"region_{(value - 1) // 2}"
        name += "_grown" if value and value % 2 == 0 else ""
        part = plain.submesh([np.flatnonzero(classes == value)], append=True)
        assert isinstance(part, trimesh.Trimesh)  # append=True: one mesh
        part.visual = trimesh.visual.TextureVisuals(
            material=PBRMaterial(
                name=name,
                baseColorFactor=[*_srgb_to_linear(palette[value]), 255],
                metallicFactor=0.0,
                roughnessFactor=0.9,
                doubleSided=True,
            )
        )
        scene.add_geometry(part, geom_name=name, node_name=name)
    glb = stem.with_suffix(".glb")
    with atomic_path(glb) as tmp:
        tmp.write_bytes(scene.export(file_type="glb"))
    written.append(glb)


def summary(detection: Detection) -> str:
    """One line for the user: what was found, or why nothing was.

    e.g. ``1 symmetry: 6 regions`` or ``no symmetry found: 3 clusters, 3
    hypotheses rejected (single region 2, d_icp above delta_sim 1)``.
    """
    symmetries = detection.symmetries
    if symmetries:
        noun = "symmetry" if len(symmetries) == 1 else "symmetries"
        described = "; ".join(
            f"{len(s.copies)} regions"
            + (f", {s.group.name}" if s.group is not None else "")
            + (
                " (continuous)"
                if getattr(getattr(s, "significance", None), "continuous", False)
                else ""
            )
            + (" (likeness)" if getattr(s, "likeness", False) else "")
            for s in symmetries
        )
        line = f"{len(symmetries)} {noun}: {described}"
        if detection.counts.get("split", {}).get("fallback"):
            # a user should know these groups fail the paper's rule as clusters
            line += (
                " (split from hypotheses the paper's rule rejects: none passed it whole;"
                " --paper-rule reports nothing then)"
            )
        return line
    counts = detection.counts
    dropped = counts.get("likenesses", 0) if detection.params.get("likenesses") == "drop" else 0
    if dropped:
        return (
            f"no symmetry found: {dropped} likeness{'es' if dropped > 1 else ''} left out "
            "(copies that slide along the surface or share one place; --likenesses last "
            "lists them)"
        )
    if not counts.get("clusters"):
        return "no symmetry found: no patches clustered together (HDBSCAN found no cluster)"
    rejected = counts.get("rejected", {})
    reasons = ", ".join(f"{k} {v}" for k, v in rejected.items() if v)
    # the paper's rule rejects a cluster whole for one pair of near copies in it;
    # splitting (docs/detect.md) often finds the copies inside
    hint = ""
    split_tried = detection.params.get("split_rejected") or detection.params.get("split_fallback")
    if rejected.get("d_icp above delta_sim") and not split_tried:
        hint = "; --split (split_rejected) keeps the groups inside them that pass"
    return (
        f"no symmetry found: {counts['clusters']} clusters, {counts['hypotheses']} "
        f"hypotheses rejected ({reasons or 'none verified'}){hint}"
    )


def _title(record: dict) -> str:
    group = record.get("group")
    name = f", {group['name']}" if group else ""
    if (record.get("significance") or {}).get("continuous"):
        name += " (continuous)"
    if (record.get("significance") or {}).get("likeness"):
        name += " (likeness)"
    # regions the mesh outputs leave out (no face took them): the legend lists fewer
    without = record.get("regions_without_faces")
    faceless = f" ({len(without)} without faces)" if without else ""
    return (
        f"symmetry {record['id']}: {len(record['regions'])} regions{faceless}{name}, "
        f"max d_ICP {record['max_d_icp']:.4f}"
    )


def write_detection(
    detection: Detection,
    out: str | os.PathLike,
    *,
    preview: bool = True,
    viewer: bool = True,
) -> list[Path]:
    """Write the files of a detection (module docstring, ``docs/detect.md``).

    Parameters
    ----------
    detection : Detection
    out : path
        Folder, created if needed.
    preview : bool
        Write ``preview.png``.
    viewer : bool
        Write ``index.html``.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    partsym.errors.EnvironmentProblem
        No space, no permission, a read-only folder, ``out`` a file: the files
        written so far are removed (:func:`partsym.io.store.output_files`), as
        they are on any other error.
    """
    from partsym.io.store import output_files

    out = Path(out)
    with output_files(out) as written:
        _write_detection_files(detection, out, written, preview=preview, viewer=viewer)
    return written


def _write_detection_files(
    detection: Detection, out: Path, written: list[Path], *, preview: bool, viewer: bool
) -> None:
    """The body of :func:`write_detection`: appends each file to ``written`` once in place."""
    from partsym.io.ply import write_points_ply
    from partsym.io.store import write_json
    from partsym.report.preview import (
        class_palette,
        colour_classes,
        region_colours,
        write_mesh_preview,
        write_preview,
    )
    from partsym.report.viewer import write_viewer

    out.mkdir(parents=True, exist_ok=True)
    for pattern in ("symmetry_*.ply", "symmetry_*.glb", "face_labels.npz"):
        for stale in out.glob(pattern):
            stale.unlink()
    cloud, shape = detection.cloud, detection.shape
    n_regions = [len(s.regions) for s in detection.symmetries]
    is_mesh = shape is not None and shape.faces is not None
    found = face_labels(detection) if is_mesh else None
    record = detection_record(detection)
    # regions that no face took: left out of the mesh outputs, listed and counted here
    # (null for point input, which has no mesh outputs)
    without = None if found is None else regions_without_faces(found.labels, n_regions)
    for k, symmetry_record in enumerate(record["symmetries"]):
        symmetry_record["regions_without_faces"] = None if without is None else without[k]
    record["counts"]["regions_without_faces"] = (
        None if without is None else sum(len(w) for w in without)
    )
    titles = [_title(s) for s in record["symmetries"]]
    json_path = out / "symmetries.json"
    write_json(json_path, record)
    written.append(json_path)
    cloud_path = out / "cloud.ply"
    write_points_ply(cloud_path, cloud.points, normals=cloud.normals, labels=cloud.part)
    written.append(cloud_path)
    if found is not None:
        _write_face_labels(out / "face_labels.npz", found, detection)
        written.append(out / "face_labels.npz")
    point_labels, point_detected = [], []
    for index, symmetry in enumerate(detection.symmetries):
        grown = symmetry.growth.regions if symmetry.growth is not None else None
        colours, labels = region_colours(len(cloud), symmetry.regions, grown)
        point_labels.append(labels)
        point_detected.append(region_colours(len(cloud), symmetry.regions)[1] >= 0)
        path = out / f"symmetry_{index}.ply"
        write_points_ply(path, cloud.points, normals=cloud.normals, colors=colours, labels=labels)
        written.append(path)
        if found is not None:
            classes = colour_classes(found.labels[index], found.detected[index])
            _write_mesh_files(
                out / f"symmetry_{index}",
                shape.vertices,
                shape.faces,
                classes,
                class_palette(n_regions[index]),
                found.labels[index],
                written,
            )
    # what the preview and viewer draw: the mesh's faces, or the cloud's points
    if found is not None:
        drawn = (shape.vertices, shape.faces, found.labels, found.detected)
    else:
        n = len(cloud)
        drawn = (
            cloud.points,
            None,
            np.array(point_labels).reshape(-1, n),
            np.array(point_detected).reshape(-1, n),
        )
    if preview:
        path = out / "preview.png"
        note = None
        if len(titles) > PREVIEW_ROWS:
            note = (
                f"showing the first {PREVIEW_ROWS} of {len(titles)} symmetries; "
                "index.html, symmetries.json and face_labels.npz hold all of them"
            )
        if found is not None:
            write_mesh_preview(
                path, *drawn, n_regions=n_regions, titles=titles, max_rows=PREVIEW_ROWS, note=note
            )
        else:
            panels = [
                (s.regions, s.growth.regions if s.growth is not None else None)
                for s in detection.symmetries
            ]
            write_preview(path, cloud.points, panels, titles=titles)
        written.append(path)
    if viewer:
        path = out / "index.html"
        title = Path(str(cloud.meta.get("source") or "shape")).name
        write_viewer(path, *drawn, n_regions=n_regions, titles=titles, title=title)
        written.append(path)
