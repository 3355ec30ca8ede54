"""Separate pieces of a mesh and samples of them that copies share.

A mesh of separate pieces (CAD scenes, OpenSCAD models, game assets) holds its
repeated elements as connected components: the cubes of a ring, the letters of
a text, the beads of a chain. Such a piece is often small: a bead of a 16k-point
cloud gets 100-300 of its points, and two copies sampled that sparsely at random
lie 0.01-0.03 apart in d_ICP from the sampling alone, above ``delta_sim``
(0.005); even a whole cube densely sampled and farthest-point reduced to 512
points sits at about 0.005. The sampling, not the shape, decides.

:func:`subdivision_samples` removes the sampling from the comparison for a mesh
piece: the centroids of a uniform subdivision of each triangle into ``k^2``
triangles, ``k`` chosen from the triangle's share of the piece's area, at most
:data:`~partsym.constants.ICP_POINTS` points where the piece has fewer faces. The
set does not depend on the order of the faces or of their vertices, and moves
with the piece under rotation, reflection, translation and uniform scale, so two
copies with the same triangulation get the same points (d_ICP about 0) and
differently triangulated copies two even, area-uniform samples.

:class:`PieceSampler` tells, for a region of cloud indices, whether it is made of
whole pieces (every cloud point of the pieces it touches), and gives those
pieces' samples; :mod:`partsym.detect.components` and the verification use them
in place of the region's cloud points.
"""

from __future__ import annotations

import numpy as np
import trimesh

from partsym.constants import ICP_POINTS


def piece_labels(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The connected piece of every face.

    Faces are connected through shared edges, after vertices at the same
    position are merged (an STL file repeats every vertex per face).

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int

    Returns
    -------
    (f,) int64
        Piece labels ``0 .. P-1``, numbered by their first face.
    """
    mesh = trimesh.Trimesh(
        np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64),
        process=False, validate=False,
    )  # fmt: skip
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(faces))
    # renumber by first face: the labels then depend on the face order only
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[inverse.ravel()]


def _barycentric_centroids(k: int) -> np.ndarray:
    """``(k^2, 3)`` barycentric coordinates of the centroids of a triangle's uniform
    subdivision into ``k^2`` triangles (a set symmetric under vertex permutations)."""
    rows = []
    for i in range(k):
        for j in range(k - i):
            rows.append((i + 1 / 3, j + 1 / 3))  # the triangle pointing like the face
            if i + j < k - 1:
                rows.append((i + 2 / 3, j + 2 / 3))  # the one pointing the other way
    uv = np.asarray(rows, dtype=np.float64) / k
    return np.column_stack([1.0 - uv.sum(axis=1), uv])


#: Relative gap below which two breakpoints of :func:`_subdivisions` are one.
BREAKPOINT_TOLERANCE = 1e-9


def _subdivisions(share: np.ndarray, n_points: int) -> np.ndarray:
    """``(f,)`` subdivisions ``k = max(1, floor(sqrt(share / a)))`` for the sub-area
    ``a`` with the largest ``sum(k^2) <= n_points``.

    The count changes only where ``a`` passes a breakpoint ``share_f / m^2``; ``a``
    is taken midway (geometrically) between two breakpoints, never at one, so that
    equal triangles of two copies, whose areas differ by rounding, get the same
    ``k`` (breakpoints closer than :data:`BREAKPOINT_TOLERANCE` count as one).
    """
    largest = int(np.floor(np.sqrt(n_points))) + 1
    m = np.arange(1, largest + 1, dtype=np.float64)
    positive = share[share > 0]  # a zero-area triangle keeps k = 1 at any sub-area
    breakpoints = np.unique((positive[:, None] / m[None, :] ** 2).ravel())
    distinct = np.concatenate([[True], breakpoints[1:] > breakpoints[:-1] * (1 + BREAKPOINT_TOLERANCE)])
    breakpoints = breakpoints[distinct]
    # one sub-area per plateau between breakpoints, and one above them all (k = 1)
    candidates = np.concatenate([np.sqrt(breakpoints[:-1] * breakpoints[1:]), [2 * breakpoints[-1]]])

    def subdivisions(sub_area: float) -> np.ndarray:
        return np.maximum(1, np.floor(np.sqrt(share / sub_area))).astype(np.int64)

    # the count falls as the sub-area grows: the first plateau that fits, by bisection
    low, high = 0, len(candidates) - 1  # the last always fits (f < n_points, k = 1)
    while low < high:
        middle = (low + high) // 2
        if int((subdivisions(float(candidates[middle])) ** 2).sum()) <= n_points:
            high = middle
        else:
            low = middle + 1
    return subdivisions(float(candidates[low]))


def subdivision_samples(triangles: np.ndarray, n_points: int = ICP_POINTS) -> np.ndarray:
    """Area-uniform points of a piece that do not depend on its triangle order.

    Each triangle is subdivided uniformly into ``k^2`` triangles of about equal
    area, ``k = max(1, floor(sqrt(area / a)))``, with the one sub-triangle area
    ``a`` for the whole piece chosen for the largest total count
    at most ``n_points``; the result is their centroids. With more faces than
    ``n_points`` every face gives its centroid (``d_ICP`` then reduces them by
    farthest-point sampling).

    Parameters
    ----------
    triangles : (f, 3, 3) float
        The piece's triangles.
    n_points : int
        The most points wanted.

    Returns
    -------
    (m, 3) float64
        ``m <= max(n_points, f)``; degenerate (zero-area) triangles give their
        centroid once.
    """
    triangles = np.asarray(triangles, dtype=np.float64)
    if triangles.ndim != 3 or triangles.shape[1:] != (3, 3) or len(triangles) == 0:
        raise ValueError(f"triangles must have shape (f, 3, 3), f >= 1, got {triangles.shape}")
    area = 0.5 * np.linalg.norm(
        np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
    )
    total = float(area.sum())
    k = np.ones(len(triangles), dtype=np.int64)
    if total > 0 and len(triangles) < n_points:
        k = _subdivisions(area / total, n_points)
    samples = [
        np.einsum("pk,fkd->fpd", _barycentric_centroids(int(value)), triangles[k == value])
        .reshape(-1, 3)
        for value in np.unique(k)
    ]  # fmt: skip
    return np.concatenate(samples)


class PieceSampler:
    """Whole-piece regions of a sampled mesh and their :func:`subdivision_samples`.

    Parameters
    ----------
    vertices : (v, 3) float
        The mesh's vertices in the cloud's coordinates.
    faces : (f, 3) int
    point_face : (n,) int
        The source face of every cloud point (:attr:`partsym.geometry.cloud.Cloud.face`).
    n_points : int
        Samples per region (:func:`subdivision_samples`).
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        point_face: np.ndarray,
        *,
        n_points: int = ICP_POINTS,
    ) -> None:
        point_face = np.asarray(point_face, dtype=np.int64)
        faces = np.asarray(faces, dtype=np.int64)
        if point_face.ndim != 1 or len(point_face) == 0:
            raise ValueError(f"point_face must be a non-empty (n,) array, got {point_face.shape}")
        if point_face.min() < 0 or point_face.max() >= len(faces):
            raise ValueError("point_face must index the faces (a cloud sampled from this mesh)")
        self.triangles = np.asarray(vertices, dtype=np.float64)[faces]
        self.face_piece = piece_labels(vertices, faces)
        #: (n,) int64: the piece of every cloud point
        self.point_piece = self.face_piece[point_face]
        self.n_pieces = int(self.face_piece.max()) + 1
        #: (P,) int64: cloud points per piece
        self.piece_points = np.bincount(self.point_piece, minlength=self.n_pieces)
        self.n_points = int(n_points)
        self._samples: dict[tuple[int, ...], np.ndarray] = {}

    def pieces_of(self, region: np.ndarray) -> tuple[int, ...] | None:
        """The pieces ``region`` is made of, when it holds all their cloud points; else None.

        Parameters
        ----------
        region : (m,) int
            Distinct cloud indices.
        """
        region = np.asarray(region, dtype=np.int64)
        if len(region) == 0:
            return None
        pieces = np.unique(self.point_piece[region])
        if int(self.piece_points[pieces].sum()) != len(np.unique(region)):
            return None
        return tuple(int(p) for p in pieces)

    def samples(self, region: np.ndarray) -> np.ndarray | None:
        """``(m, 3)`` float64 samples of the whole pieces of ``region``, or None when
        ``region`` is not made of whole pieces (then its cloud points stand)."""
        pieces = self.pieces_of(region)
        if pieces is None:
            return None
        found = self._samples.get(pieces)
        if found is None:
            triangles = self.triangles[np.isin(self.face_piece, pieces)]
            found = subdivision_samples(triangles, self.n_points)
            found.flags.writeable = False
            self._samples[pieces] = found
        return found

    def clouds(self, regions: list[np.ndarray]) -> list[np.ndarray | None]:
        """:meth:`samples` of every region."""
        return [self.samples(region) for region in regions]

    @classmethod
    def from_cloud(cls, shape, cloud, *, n_points: int = ICP_POINTS) -> PieceSampler | None:
        """The sampler of a cloud sampled from a mesh shape; None for point input.

        Parameters
        ----------
        shape : partsym.io.mesh.Shape
            The shape ``cloud`` was sampled from.
        cloud : partsym.geometry.cloud.Cloud
        """
        if shape is None or not shape.is_mesh or (np.asarray(cloud.face) < 0).any():
            return None
        vertices = (np.asarray(shape.vertices, dtype=np.float64) - cloud.centre) / cloud.scale
        return cls(vertices, shape.faces, cloud.face, n_points=n_points)
