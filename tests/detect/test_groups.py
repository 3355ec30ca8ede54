"""partsym.detect.groups: a symmetry's group named from its copies.

References are analytic: copies of one asymmetric blob (or of a symmetric box)
placed by known rotations, reflections, translations and scales, so the group
that made them is known. The maps handed in are deliberately not always the
ones that made the copies (a symmetric copy admits several): the name must come
from the arrangement.
"""

from __future__ import annotations

import numpy as np
import pytest

from partsym.detect.detector import cloud_spacing
from partsym.detect.groups import KINDS, SymmetryGroup, identify_group


def _rotation(axis, degrees) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = np.deg2rad(degrees)
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _affine(linear, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = linear, translation
    return m


def _blob(n=600, seed=0) -> np.ndarray:
    """An asymmetric surface-like blob off the origin: a bent, tapered strip."""
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(0, 1, n), rng.uniform(-1, 1, n)
    return np.stack([0.3 + 0.25 * u, 0.05 * v * (1 + u), 0.04 * u**2 + 0.08 * v * u], axis=1)


def _box(n=1200, seed=0, size=(0.1, 0.1, 0.6)) -> np.ndarray:
    """Points on the surface of an axis-aligned box centred at the origin (symmetric)."""
    rng = np.random.default_rng(seed)
    half = np.asarray(size) / 2
    points = rng.uniform(-half, half, (n, 3))
    axis = rng.integers(0, 3, n)
    points[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1, 1) * half[axis]
    return points


def _name(maps, piece=None, given=None):
    """Name the copies of ``piece`` under ``maps``; ``given`` are the maps handed in."""
    piece = _blob() if piece is None else piece
    parts = [piece @ m[:3, :3].T + m[:3, 3] for m in maps]
    points = np.concatenate(parts)
    starts = np.cumsum([0] + [len(p) for p in parts])
    regions = [np.arange(starts[i], starts[i + 1]) for i in range(len(parts))]
    transforms = np.stack(maps if given is None else given)
    return identify_group(points, regions, transforms, cloud_spacing(points))


def test_rotations_about_one_axis_are_cyclic():
    group = _name([_affine(_rotation([0, 0, 1], 360 * k / 5)) for k in range(5)])
    assert (group.kind, group.name, group.order, group.copies) == ("cyclic", "cyclic C5", 5, 5)
    np.testing.assert_allclose(np.abs(group.axis), [0, 0, 1], atol=0.02)
    assert group.elements == 5


@pytest.mark.parametrize("teeth", [3, 8, 10])
def test_turns_and_mirrors_are_dihedral_with_the_right_order(teeth):
    # each "tooth" is the blob and its mirror image in the plane y = 0: symmetric
    blob = _blob()
    tooth = np.concatenate([blob, blob * [1, -1, 1]])
    group = _name([_affine(_rotation([0, 0, 1], 360 * k / teeth)) for k in range(teeth)], tooth)
    assert group.kind == "dihedral" and group.name == f"dihedral D{teeth}"
    assert group.order == teeth and group.elements == 2 * teeth
    assert len([p for p in group.planes if abs(p.normal[2]) < 1e-3]) == teeth


def test_four_box_legs_at_a_rectangle_are_d2_whatever_maps_icp_picked():
    corners = [(-0.6, -0.35), (0.6, -0.35), (-0.6, 0.35), (0.6, 0.35)]
    maps = [_affine(np.eye(3), (x, y, 0.3)) for x, y in corners]
    # the legs are symmetric boxes: a half-turn about the leg's axis is as good a map
    given = [maps[0]] + [m @ _affine(_rotation([0, 0, 1], 180)) for m in maps[1:]]
    group = _name(maps, _box(), [np.eye(4)] + [g @ np.linalg.inv(maps[0]) for g in given[1:]])
    assert group.name == "dihedral D2" and group.order == 2 and group.elements == 4
    # candidate axes come from the sampled copies' centroids: a degree or so off
    np.testing.assert_allclose(np.abs(group.axis), [0, 0, 1], atol=0.02)


def test_a_square_of_legs_is_d4():
    corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
    group = _name([_affine(np.eye(3), (x, y, 0.3)) for x, y in corners], _box())
    assert group.name == "dihedral D4" and group.elements == 8


def test_one_mirror_plane_is_a_reflection():
    normal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    mirror = _affine(np.eye(3) - 2 * np.outer(normal, normal), 2 * 0.05 * normal)
    group = _name([np.eye(4), mirror])
    assert group.kind == "reflection" and group.name == "reflection"
    (plane,) = group.planes
    np.testing.assert_allclose(np.abs(plane.normal), np.abs(normal), atol=1e-6)


def test_a_row_is_a_translation_with_its_step():
    group = _name([_affine(np.eye(3), (0.0, 0.4 * k, 0.0)) for k in range(5)])
    assert (group.kind, group.name, group.counts) == ("translation", "translation", (5,))
    (step,) = group.steps
    np.testing.assert_allclose(np.abs(step), [0, 0.4, 0], atol=1e-3)


def test_a_grid_is_a_translation_grid():
    maps = [_affine(np.eye(3), (0.9 * i, 0.6 * j, 0.0)) for i in range(3) for j in range(2)]
    group = _name(maps)
    assert group.kind == "translation" and group.name == "translation grid 3x2"
    assert group.counts == (3, 2)


def test_translated_copies_in_no_row_or_grid_are_translations():
    offsets = [(0.0, 0.0, 0.0), (0.9, 0.3, 0.0), (0.2, 1.1, 0.0), (1.3, 1.6, 0.4)]
    group = _name([_affine(np.eye(3), o) for o in offsets])
    assert (group.kind, group.name, len(group.steps)) == ("translation", "translations", 3)
    np.testing.assert_allclose(group.steps[2], offsets[3], atol=1e-3)


def test_a_screw_is_helical():
    maps = [_affine(_rotation([0, 0, 1], 40 * k), (0.0, 0.0, 0.15 * k)) for k in range(6)]
    group = _name(maps)
    assert group.kind == "helical" and group.angle_deg == pytest.approx(40, abs=0.5)
    np.testing.assert_allclose(np.abs(group.steps[0]), [0, 0, 0.15], atol=1e-3)


def test_the_six_faces_of_a_cube_are_octahedral():
    face = np.random.default_rng(0).uniform(-1, 1, (900, 3))
    face[:, 2] = 1.0  # the face z = 1
    turns = [
        np.eye(3),
        _rotation([1, 0, 0], 90),
        _rotation([1, 0, 0], 180),
        _rotation([1, 0, 0], -90),
        _rotation([0, 1, 0], 90),
        _rotation([0, 1, 0], -90),
    ]
    group = _name([_affine(r) for r in turns], face)
    assert group.kind == "octahedral" and group.order == 4 and group.elements == 48


def test_copies_at_other_sizes_are_a_scale():
    group = _name([np.eye(4), _affine(1.6 * np.eye(3), (0.0, 0.8, 0.0))])
    assert group.kind == "scale" and group.name == "scale 1.6"
    assert group.scales == (1.0, pytest.approx(1.6))


def test_unrelated_maps_are_mixed():
    maps = [np.eye(4), _affine(_rotation([0, 0, 1], 90)), _affine(_rotation([1, 0, 0], 90))]
    group = _name(maps)
    assert group.kind == "mixed" and group.name == "mixed"


def test_the_record_is_json_and_names_every_kind():
    group = _name([_affine(_rotation([0, 0, 1], 120 * k)) for k in range(3)])
    record = group.record()
    assert record["kind"] in KINDS and record["name"] == "cyclic C3" and record["order"] == 3
    assert isinstance(group, SymmetryGroup)
    import json

    assert json.loads(json.dumps(record)) == record


def test_regions_and_maps_must_agree():
    with pytest.raises(ValueError, match="3 regions but 2 transforms"):
        identify_group(np.zeros((3, 3)), [np.array([0]), np.array([1]), np.array([2])],
                       np.stack([np.eye(4)] * 2), spacing=0.1)  # fmt: skip
