"""A small software renderer for mesh previews: orthographic views, a z-buffer,
flat two-sided Lambert shading, supersampled.

:func:`render_views` rasterises a triangle mesh once per view into a buffer of the
face seen at every pixel (:class:`RenderedView`); :meth:`RenderedView.image`
then paints it with any per-face colours. Colouring is separate from
rasterising because a preview shows one mesh under many colourings (one per
symmetry): the costly part runs once per view, not once per panel.

Why not Matplotlib's ``Poly3DCollection``: it orders whole polygons by depth
(painter's algorithm), which is wrong wherever faces interleave, and it draws
tens of thousands of polygons per second, where a preview has three views of a
mesh of up to millions of faces. Here every pixel centre inside a face's
screen bounding box is tested with barycentric coordinates, in chunks of at
most ``chunk`` candidates, and the nearest face wins; faces smaller than a
pixel may cover no pixel centre and are simply not seen, as in any rasteriser.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["AMBIENT", "DIFFUSE", "LIGHT", "VIEWS", "RenderedView", "rasterise", "render_views"]

_OBLIQUE = (np.radians(35.0), np.radians(25.0))  # azimuth from +z towards +x, elevation

#: View name -> direction from the shape towards the camera (y is up, as in
#: PartNet and glTF). The image's up is world +y, except for the top view, whose
#: up is -z (the shape's back at the top of the image).
VIEWS: dict[str, tuple[float, float, float]] = {
    "oblique": (
        float(np.sin(_OBLIQUE[0]) * np.cos(_OBLIQUE[1])),
        float(np.sin(_OBLIQUE[1])),
        float(np.cos(_OBLIQUE[0]) * np.cos(_OBLIQUE[1])),
    ),
    "front": (0.0, 0.0, 1.0),
    "side": (1.0, 0.0, 0.0),
    "top": (0.0, 1.0, 0.0),
}

#: Shading: ``AMBIENT + DIFFUSE * |n . LIGHT|`` per face, multiplying its colour,
#: so a shaded pixel keeps its colour's hue (the viewer of :mod:`.viewer` uses the
#: same constants). Two-sided (``abs``) because meshes in the wild mix orientations.
AMBIENT = 0.4
DIFFUSE = 0.6
#: Light direction in the camera frame (x right, y up, z towards the viewer): from
#: a little above and left of the camera, so no visible face is left dark.
LIGHT = tuple(float(v) for v in np.array([-0.2, 0.35, 1.0]) / np.linalg.norm([-0.2, 0.35, 1.0]))


def view_rotation(towards_camera: Sequence[float]) -> np.ndarray:
    """World-to-camera rotation: rows are the camera's right, up and back axes.

    Parameters
    ----------
    towards_camera : (3,) float
        Direction from the shape to the camera (need not be unit).

    Returns
    -------
    (3, 3) float64
    """
    back = np.asarray(towards_camera, dtype=np.float64)
    back = back / np.linalg.norm(back)
    # looking straight down (or up) y, world y cannot be the image's up: use -z
    hint = np.array([0.0, 0.0, -np.sign(back[1])]) if abs(back[1]) > 0.999 else np.eye(3)[1]
    right = np.cross(hint, back)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(back, right), back])


def rasterise(
    screen: np.ndarray,
    faces: np.ndarray,
    width: int,
    height: int,
    *,
    chunk: int = 1 << 20,
) -> np.ndarray:
    """The nearest face at every pixel centre.

    Parameters
    ----------
    screen : (v, 3) float
        Vertex ``x`` (pixels, right), ``y`` (pixels, down) and depth (smaller is
        nearer).
    faces : (f, 3) int
    width, height : int
        Image size in pixels.
    chunk : int
        Most candidate pixels handled at once (memory: about 100 bytes each).

    Returns
    -------
    (height, width) int64
        Face index at each pixel, ``-1`` where no face covers its centre.
    """
    screen = np.asarray(screen, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    x, y, z = (screen[faces, k] for k in range(3))  # (f, 3) each
    # Pixel (i, j) has its centre at (j + 0.5, i + 0.5): the bounding box in
    # pixel indices of the centres a face can cover.
    x_lo = np.maximum(np.ceil(x.min(axis=1) - 0.5), 0).astype(np.int64)
    x_hi = np.minimum(np.floor(x.max(axis=1) - 0.5), width - 1).astype(np.int64)
    y_lo = np.maximum(np.ceil(y.min(axis=1) - 0.5), 0).astype(np.int64)
    y_hi = np.minimum(np.floor(y.max(axis=1) - 0.5), height - 1).astype(np.int64)
    box_w, box_h = x_hi - x_lo + 1, y_hi - y_lo + 1
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    # edge-on faces (zero screen area) cover nothing and would divide by zero
    alive = np.flatnonzero((box_w > 0) & (box_h > 0) & (np.abs(area) > 1e-12))
    # Barycentric weights of vertices 1 and 2, and depth, as planes a*px + b*py + c.
    inv = 1.0 / area[alive]
    x0, y0, z0 = x[alive, 0], y[alive, 0], z[alive, 0]
    dx1, dy1, dz1 = x[alive, 1] - x0, y[alive, 1] - y0, z[alive, 1] - z0
    dx2, dy2, dz2 = x[alive, 2] - x0, y[alive, 2] - y0, z[alive, 2] - z0
    a1, b1 = dy2 * inv, -dx2 * inv
    a2, b2 = -dy1 * inv, dx1 * inv
    planes = np.stack(
        [a1, b1, -(a1 * x0 + b1 * y0), a2, b2, -(a2 * x0 + b2 * y0)], axis=1
    )  # (k, 6)
    depth_a = dz1 * a1 + dz2 * a2
    depth_b = dz1 * b1 + dz2 * b2
    depth_plane = np.stack([depth_a, depth_b, z0 - depth_a * x0 - depth_b * y0], axis=1)

    best_depth = np.full(width * height, np.inf)
    best_face = np.full(width * height, -1, dtype=np.int64)
    counts = box_w[alive] * box_h[alive]
    ends = np.cumsum(counts)
    start = 0
    while start < len(alive):
        done = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, done + chunk, side="right")), start + 1)
        local = np.arange(start, stop)
        n = counts[local]
        owner = np.repeat(local, n)
        offset = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        w = box_w[alive][owner]
        px = x_lo[alive][owner] + offset % w
        py = y_lo[alive][owner] + offset // w
        cx, cy = px + 0.5, py + 0.5
        p = planes[owner]
        l1 = p[:, 0] * cx + p[:, 1] * cy + p[:, 2]
        l2 = p[:, 3] * cx + p[:, 4] * cy + p[:, 5]
        # a small tolerance closes hairline cracks between neighbouring faces
        inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1.0 + 1e-9)
        d = depth_plane[owner, 0] * cx + depth_plane[owner, 1] * cy + depth_plane[owner, 2]
        pixel = (py * width + px)[inside]
        d, owner = d[inside], owner[inside]
        order = np.lexsort((d, pixel))  # per pixel, nearest first
        pixel, d, owner = pixel[order], d[order], owner[order]
        first = np.ones(len(pixel), dtype=bool)
        first[1:] = pixel[1:] != pixel[:-1]
        pixel, d, owner = pixel[first], d[first], owner[first]
        nearer = d < best_depth[pixel]
        best_depth[pixel[nearer]] = d[nearer]
        best_face[pixel[nearer]] = alive[owner[nearer]]
        start = stop
    return best_face.reshape(height, width)


@dataclass
class RenderedView:
    """One view of a mesh: the face at every (supersampled) pixel and its shade.

    Attributes
    ----------
    name : str
    face : (H * s, W * s) int64
        Face index per supersampled pixel, ``-1`` for background.
    shade : (f,) float64
        Lambert factor of every face in this view, in ``[AMBIENT, 1]``.
    supersample : int
        ``s``: each output pixel averages ``s x s`` samples.
    """

    name: str
    face: np.ndarray
    shade: np.ndarray
    supersample: int

    def image(self, face_colours: np.ndarray, background: int = 255) -> np.ndarray:
        """Paint the view.

        Parameters
        ----------
        face_colours : (f, 3) uint8
        background : int
            Grey level where no face is seen.

        Returns
        -------
        (H, W, 3) uint8
        """
        shaded = np.empty((len(self.shade) + 1, 3), dtype=np.float32)
        shaded[:-1] = np.asarray(face_colours, dtype=np.float32) * self.shade[:, None]
        shaded[-1] = background  # the last row stands for "no face"
        samples = shaded[np.where(self.face >= 0, self.face, len(self.shade))]
        s = self.supersample
        # average each s x s block: a sum of s * s strided views (faster than a 5-d mean)
        pixels = sum(samples[i::s, j::s] for i in range(s) for j in range(s)) / (s * s)
        return np.clip(np.round(pixels), 0, 255).astype(np.uint8)


def render_views(
    vertices: np.ndarray,
    faces: np.ndarray,
    views: Sequence[str] = ("oblique", "front", "top"),
    size: int = 300,
    *,
    supersample: int = 2,
    margin: float = 0.04,
) -> list[RenderedView]:
    """Rasterise a mesh from several views, all at one scale.

    The shape's bounding-box centre is at each image's centre, and its bounding
    sphere (about that centre) fits the image, so every view shows the whole
    shape at the same scale.

    Parameters
    ----------
    vertices : (v, 3) float
        Any units (y up).
    faces : (f, 3) int
    views : sequence of str
        Names in :data:`VIEWS`.
    size : int
        Output image side in pixels.
    supersample : int
        Samples per pixel side (2: 4 samples a pixel, for anti-aliased edges).
    margin : float
        Share of the image left empty on each side.

    Returns
    -------
    list of RenderedView
        One per view, in order.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must be (v, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (f, 3), got {faces.shape}")
    unknown = [v for v in views if v not in VIEWS]
    if unknown:
        raise ValueError(f"unknown views {unknown}; known: {sorted(VIEWS)}")
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    local = vertices - centre
    radius = float(np.linalg.norm(local, axis=1).max()) or 1.0
    pixels = size * supersample
    scale = pixels * (1 - 2 * margin) / (2 * radius)
    normals = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    rendered = []
    for name in views:
        rotation = view_rotation(VIEWS[name])
        camera = local @ rotation.T
        screen = np.column_stack(
            [pixels / 2 + camera[:, 0] * scale, pixels / 2 - camera[:, 1] * scale, -camera[:, 2]]
        )
        face = rasterise(screen, faces, pixels, pixels)
        shade = AMBIENT + DIFFUSE * np.abs((normals @ rotation.T) @ np.asarray(LIGHT))
        rendered.append(RenderedView(name, face, shade, supersample))
    return rendered
