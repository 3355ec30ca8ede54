"""partsym.detect.significance: copies by design told from likenesses.

References are shapes whose answer is known by construction: patches of one flat
plate and the two halves of a long extruded channel slide along the surface
(likenesses); separate boxes, a cube's faces and a plate's two interleaved
halves do not slide, and the interleaved halves share one place.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from partsym.detect.detector import cloud_spacing
from partsym.detect.significance import (
    LIKENESS_MODES,
    ON_SURFACE,
    Significance,
    significance,
)


def _sample(mesh: trimesh.Trimesh, n: int = 12000, seed: int = 0) -> np.ndarray:
    points, _ = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return np.asarray(points, dtype=np.float64)


def _identity_maps(k: int) -> np.ndarray:
    return np.stack([np.eye(4)] * k)


def _measure(points, copies):
    return significance(points, copies, _identity_maps(len(copies)), cloud_spacing(points))


def test_patches_of_one_flat_plate_slide():
    points = _sample(trimesh.creation.box((4.0, 4.0, 0.05)))
    top = np.flatnonzero(points[:, 2] > 0.02)
    centres = np.array([[-1.0, -1.0], [1.0, 1.0]])
    copies = [top[np.linalg.norm(points[top, :2] - c, axis=1) < 0.5] for c in centres]
    result = _measure(points, copies)
    assert result.likeness and result.reason == "copies slide along the surface"
    assert result.slide >= ON_SURFACE


def test_the_halves_of_a_long_channel_slide_into_each_other():
    # a U channel 4 long (y): its front and back halves are related by a translation,
    # and by every shorter slide along it
    base = trimesh.creation.box((1.2, 4.0, 0.1))
    walls = [trimesh.creation.box((0.1, 4.0, 0.7)) for _ in range(2)]
    walls[0].apply_translation((-0.55, 0, 0.35))
    walls[1].apply_translation((0.55, 0, 0.35))
    points = _sample(trimesh.util.concatenate([base, *walls]), 20000)
    copies = [np.flatnonzero(points[:, 1] < 0), np.flatnonzero(points[:, 1] >= 0)]
    shift = np.eye(4)
    shift[1, 3] = 2.0
    maps = np.stack([np.eye(4), shift])
    result = significance(points, copies, maps, cloud_spacing(points))
    assert result.likeness and result.slide >= ON_SURFACE
    # turned about the channel's axis it leaves the surface: no continuous symmetry
    axis = (np.array([0.0, 1.0, 0.0]), points[copies[0]].mean(axis=0))
    turned = significance(points, copies, maps, cloud_spacing(points), axis=axis)
    assert turned.likeness and not turned.continuous


def _spring(turns=2, n=16000, radius=1.0, tube=0.15, pitch=0.8, seed=0):
    """Points on a helical tube (a screw-invariant surface): its turns, and the step."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 2 * np.pi * turns, n)
    v = rng.uniform(0, 2 * np.pi, n)
    radial = radius + tube * np.cos(v)
    points = np.stack(
        [radial * np.cos(u), radial * np.sin(u), pitch * u / (2 * np.pi) + tube * np.sin(v)], axis=1
    )
    turn = (u // (2 * np.pi)).astype(int)
    return points, [np.flatnonzero(turn == k) for k in range(turns)], pitch


def test_a_springs_turns_are_copies_and_turn_onto_the_surface():
    from scipy.spatial import cKDTree

    from partsym.detect.significance import _Surface, _turns_on_surface

    points, copies, pitch = _spring()
    step = np.eye(4)
    step[2, 3] = pitch
    spacing = cloud_spacing(points)
    # moved half a turn's pitch the tube lies between its coils: no slide
    result = significance(points, copies, np.stack([np.eye(4), step]), spacing)
    assert result.slide < ON_SURFACE and not result.likeness
    # turned about its axis a turn is the helix moved along itself
    tree = cKDTree(points)
    copy = points[copies[0][::20]]
    centroids = np.array([points[c].mean(axis=0) for c in copies])
    tolerance = max(3 * spacing, 0.06 * np.linalg.norm(copy - copy.mean(0), axis=1).max())
    axis = (np.array([0.0, 0.0, 1.0]), np.zeros(3))
    surface = _Surface(tree, None, tolerance)
    assert _turns_on_surface(surface, centroids, copy, None, 0, axis)
    tilted = (np.array([1.0, 0.0, 0.0]), np.zeros(3))
    assert not _turns_on_surface(surface, centroids, copy, None, 0, tilted)


def test_a_thin_leg_slid_into_itself_is_not_on_the_surface_by_its_normals():
    # two thin cylinders joined by a board: slid along themselves, their ends land
    # inside (within the tolerance of their walls, but across them)
    parts = [trimesh.creation.box((3.0, 0.6, 0.05))]
    for x in (-1.2, 1.2):
        leg = trimesh.creation.cylinder(radius=0.03, height=1.2, sections=24)
        leg.apply_translation((x, 0.0, -0.625))
        parts.append(leg)
    mesh = trimesh.util.concatenate(parts)
    points, face = trimesh.sample.sample_surface_even(mesh, 16000, seed=0)
    points = np.asarray(points)
    normals = np.asarray(mesh.face_normals[face])
    legs = [np.flatnonzero((points[:, 2] < -0.05) & (np.sign(points[:, 0]) == s)) for s in (-1, 1)]
    spacing = cloud_spacing(points)
    without = significance(points, legs, _identity_maps(2), spacing)
    with_normals = significance(points, legs, _identity_maps(2), spacing, normals=normals)
    assert with_normals.slide < without.slide and not with_normals.likeness


def test_separate_boxes_and_a_cubes_faces_are_copies_by_design():
    legs = []
    for x, y in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
        leg = trimesh.creation.box((0.1, 0.1, 0.9))
        leg.apply_translation((x, y, 0.45))
        legs.append(leg)
    points = _sample(trimesh.util.concatenate(legs))
    copies = [
        np.flatnonzero((np.sign(points[:, 0]) == x) & (np.sign(points[:, 1]) == y))
        for x, y in ((-1, -1), (1, -1), (-1, 1), (1, 1))
    ]
    result = _measure(points, copies)
    assert not result.likeness and result.reason is None and result.slide < ON_SURFACE
    assert result.separation > 1.0

    cube = _sample(trimesh.creation.box((2.0, 2.0, 2.0)))
    faces = [np.flatnonzero(cube[:, a] * s > 0.999) for a in range(3) for s in (1, -1)]
    assert not _measure(cube, faces).likeness


def test_interleaved_halves_of_one_part_share_one_place():
    points = _sample(trimesh.creation.box((1.6, 1.0, 0.08)))
    upper = np.flatnonzero(points[:, 2] >= 0)
    lower = np.flatnonzero(points[:, 2] < 0)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    result = significance(points, [upper, lower], np.stack([np.eye(4), mirror]),
                          cloud_spacing(points))  # fmt: skip
    assert result.likeness and result.reason == "copies share one place"
    assert result.separation < 0.25


def test_copies_at_other_scales_never_share_a_place():
    # two concentric spheres: a scale symmetry, centroids together
    small, large = (
        _sample(trimesh.creation.icosphere(3, 0.5)),
        _sample(trimesh.creation.icosphere(3, 1.0)),
    )
    points = np.concatenate([small, large])
    copies = [np.arange(len(small)), np.arange(len(small), len(points))]
    grown = np.diag([2.0, 2.0, 2.0, 1.0])
    result = significance(points, copies, np.stack([np.eye(4), grown]), cloud_spacing(points))
    assert result.reason != "copies share one place"


def test_the_record_and_the_modes():
    record = Significance(0.5, 2.0, False, None).record()
    assert record == {"slide": 0.5, "separation": 2.0, "likeness": False, "reason": None,
                      "continuous": False}  # fmt: skip
    assert LIKENESS_MODES == ("drop", "last", "keep")


@pytest.mark.parametrize("mode", ["drop", "last", "keep"])
def test_detection_drops_ranks_last_or_keeps_likenesses(mode):
    from partsym.detect import detect
    from partsym.io.mesh import shape_from_arrays

    # a flat plate with four blocks: their D4 is a symmetry by design
    plate = trimesh.creation.box((3.0, 3.0, 0.1))
    bumps = []
    for x, y in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
        bump = trimesh.creation.box((0.6, 0.4, 0.4))
        bump.apply_translation((x, y, 0.25))
        bumps.append(bump)
    mesh = trimesh.util.concatenate([plate, *bumps])
    shape = shape_from_arrays(np.asarray(mesh.vertices), np.asarray(mesh.faces), source="plate")
    detection = detect(shape, model="descriptor", n_points=8192, n_centres=128,
                       sizes=(512, 1024), params={"likenesses": mode}, n_jobs=1)  # fmt: skip
    flags = [s.likeness for s in detection.symmetries]
    assert detection.symmetries and not flags[0]
    assert detection.symmetries[0].group.name == "dihedral D4"
    if mode == "drop":
        assert not any(flags)
    if mode == "last":
        assert flags == sorted(flags)  # every likeness after every symmetry
    if mode == "keep":
        assert all(s.significance is None for s in detection.symmetries)
        assert detection.counts["likenesses"] == 0
    if mode == "last":
        assert detection.counts["likenesses"] == flags.count(True)
