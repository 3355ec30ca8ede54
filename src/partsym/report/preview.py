"""Colours and preview figures of detected symmetries.

Like the paper's figures: one colour per region of a symmetry, a dark shade for
the detected region and a light shade of the same hue for what growing added;
everything else light grey. :func:`region_colours` colours cloud points;
:func:`colour_classes` and :func:`class_palette` give the same colours as a
class per element (0 grey, ``1 + 2k`` dark, ``2 + 2k`` light shade of region
``k``) for the mesh outputs. :func:`write_mesh_preview` draws a shaded mesh from
three views, one row per symmetry (:mod:`.render`); :func:`write_preview`, the
scatter of a cloud, is the fallback for point-file input.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Colour of points outside every region.
GREY = np.array([205, 205, 205], dtype=np.uint8)


# Tableau-like qualitative hues, dark shades; the light shade mixes with white.
_HUES = np.array(
    [
        [31, 119, 180],
        [214, 39, 40],
        [44, 160, 44],
        [148, 103, 189],
        [255, 127, 14],
        [23, 190, 207],
        [140, 86, 75],
        [227, 119, 194],
        [188, 189, 34],
        [127, 127, 127],
    ],
    dtype=np.float64,
)


_LIGHT = 0.55  # share of white in the light shade


def _hue(index: int) -> np.ndarray:
    base = _HUES[index % len(_HUES)]
    # beyond ten regions, darken cyclically so neighbours in the list still differ
    return base * (1.0 - 0.25 * ((index // len(_HUES)) % 3))


def region_colours(
    n_points: int,
    regions: Sequence[np.ndarray],
    grown: Sequence[np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-point colours and labels of one symmetry.

    Parameters
    ----------
    n_points : int
    regions : sequence of (m_i,) int
        Detected regions (dark shades); a point in several keeps the first.
    grown : sequence of (k_i,) int, optional
        Grown regions, one per detected region (light shades where they add points).

    Returns
    -------
    colours : (n_points, 3) uint8
    labels : (n_points,) int32
        Region index of each point, ``-1`` outside every region.
    """
    colours = np.tile(GREY, (n_points, 1))
    labels = np.full(n_points, -1, dtype=np.int32)
    if grown is not None:
        for index in range(len(grown) - 1, -1, -1):
            hue = _hue(index)
            colours[grown[index]] = np.round(hue + _LIGHT * (255.0 - hue)).astype(np.uint8)
            labels[grown[index]] = index
    for index in range(len(regions) - 1, -1, -1):
        colours[regions[index]] = np.round(_hue(index)).astype(np.uint8)
        labels[regions[index]] = index
    return colours, labels


def class_palette(n_regions: int) -> np.ndarray:
    """Colours of the classes of :func:`colour_classes`.

    Parameters
    ----------
    n_regions : int

    Returns
    -------
    (1 + 2 * n_regions, 3) uint8
        :data:`GREY`, then the dark and the light shade of each region.
    """
    palette = np.empty((1 + 2 * n_regions, 3), dtype=np.uint8)
    palette[0] = GREY
    for index in range(n_regions):
        hue = _hue(index)
        palette[1 + 2 * index] = np.round(hue)
        palette[2 + 2 * index] = np.round(hue + _LIGHT * (255.0 - hue))
    return palette


def colour_classes(labels: np.ndarray, detected: np.ndarray | None = None) -> np.ndarray:
    """Colour class of each element (face or point) of one symmetry.

    Parameters
    ----------
    labels : (n,) int
        Region index, ``-1`` outside every region.
    detected : (n,) bool, optional
        Whether the element lies in the detected region (dark shade) rather than
        only in what growing added (light shade); all detected when omitted.

    Returns
    -------
    (n,) int64
        ``0`` outside, ``1 + 2k`` detected in region ``k``, ``2 + 2k`` grown into
        region ``k``: indices into :func:`class_palette`.
    """
    labels = np.asarray(labels, dtype=np.int64)
    light = np.zeros(len(labels), dtype=np.int64)
    if detected is not None:
        detected = np.asarray(detected, dtype=bool)
        if detected.shape != labels.shape:
            raise ValueError(f"detected {detected.shape} does not match labels {labels.shape}")
        light = (~detected).astype(np.int64)
    return np.where(labels >= 0, 1 + 2 * labels + light, 0)


def legend_entries(
    n_regions: int,
    classes: np.ndarray,
    *,
    max_regions: int = 8,
    unit: str = "faces",
    drop_empty: bool = False,
) -> list[tuple[str, np.ndarray]]:
    """Legend lines of one symmetry: ``(text, (3,) uint8 colour)``.

    One line per region (its dark shade and how many elements it holds), the
    first ``max_regions`` of them and then a count of the rest; a line for the
    light shade when growing coloured any element; one for grey. With
    ``drop_empty``, regions holding no element are left out (the others keep
    their index and colour, so they match the labels; the mesh outputs: a
    region no face took).
    """
    palette = class_palette(n_regions)
    counts = np.bincount(np.asarray(classes, dtype=np.int64), minlength=len(palette))
    sizes = counts[1 : 1 + 2 * n_regions : 2] + counts[2 : 2 + 2 * n_regions : 2]
    listed = [index for index in range(n_regions) if sizes[index] or not drop_empty]
    entries = []
    for index in listed[:max_regions]:
        entries.append((f"region {index} ({int(sizes[index])} {unit})", palette[1 + 2 * index]))
    if len(listed) > max_regions:
        entries.append((f"... and {len(listed) - max_regions} more regions", GREY))
    if counts[2::2].sum():
        entries.append(("lighter: added by growing", palette[2]))
    entries.append((f"no region ({int(counts[0])} {unit})", palette[0]))
    return entries


def _font(size: int, bold: bool = False):
    """DejaVu Sans from Matplotlib's data (always installed with it), else PIL's own."""
    from PIL import ImageFont

    try:
        import matplotlib

        name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
        return ImageFont.truetype(
            os.path.join(matplotlib.get_data_path(), "fonts", "ttf", name), size
        )
    except (ImportError, OSError):
        return ImageFont.load_default()


def write_mesh_preview(
    path: str | os.PathLike,
    vertices: np.ndarray,
    faces: np.ndarray,
    labels: np.ndarray,
    detected: np.ndarray | None = None,
    *,
    n_regions: Sequence[int] | None = None,
    titles: Sequence[str] | None = None,
    max_rows: int = 6,
    views: Sequence[str] = ("oblique", "front", "top"),
    panel: int = 300,
    note: str | None = None,
) -> None:
    """The shaded mesh from three views, one row per symmetry, with a legend, as a PNG.

    Parameters
    ----------
    path : path
    vertices : (v, 3) float
        Any units (y up).
    faces : (f, 3) int
    labels : (K, f) int
        Region of each face per symmetry, ``-1`` outside (K may be 0).
    detected : (K, f) bool, optional
        Detected (dark) vs only grown (light) faces, see :func:`colour_classes`.
    n_regions : sequence of int, optional
        Regions per symmetry (default: the largest label + 1). The legend lists
        those that hold a face; a region no face took is left out of it.
    titles : sequence of str, optional
        One per symmetry.
    max_rows : int
        Symmetries beyond this are not drawn; a line under the figure says so.
    views : sequence of str
        Names in :data:`partsym.report.render.VIEWS`.
    panel : int
        Side of one view, in pixels.
    note : str, optional
        Replaces the line written when symmetries are left out.

    Notes
    -----
    The image is ``len(views) * panel + 250`` pixels wide; each row is a
    26-pixel title line over the views and the legend, and a 22-pixel line
    closes the image when symmetries are left out (or ``note`` is given).
    Every view is rendered once (:func:`partsym.report.render.render_views`)
    and repainted per row, and the page is composed with NumPy and Pillow
    (no Matplotlib figure), so the cost is about three rasterisations whatever
    the number of rows: 1.5-2 s for 50,000 faces and six rows on a busy 2-core
    machine.
    """
    from PIL import Image, ImageDraw

    from partsym.io.store import atomic_path
    from partsym.report.render import render_views

    faces = np.asarray(faces, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64).reshape(-1, len(faces))
    if detected is not None:
        detected = np.asarray(detected, dtype=bool).reshape(labels.shape)
    total = len(labels)
    rows = max(1, min(total, max_rows))
    rendered = render_views(vertices, faces, views, panel)
    title_px, legend_px, swatch = 26, 250, 12
    footer = note or (f"showing the first {rows} of {total} symmetries" if total > max_rows else "")
    width = len(views) * panel + legend_px
    height = rows * (panel + title_px) + (22 if footer else 0)
    page = np.full((height, width, 3), 255, dtype=np.uint8)
    texts: list[tuple[int, int, str, int, tuple[int, int, int], bool]] = []  # x, y, text, size, colour, bold
    for row in range(rows):
        top = row * (panel + title_px)
        if total:
            count = int(n_regions[row]) if n_regions is not None else int(labels[row].max()) + 1
            classes = colour_classes(labels[row], None if detected is None else detected[row])
            title = titles[row] if titles else f"symmetry {row}"
        else:
            count, classes, title = 0, np.zeros(len(faces), dtype=np.int64), "no symmetry found"
        colours = class_palette(max(count, 0))[classes]
        texts.append((8, top + 6, title, 13, (0, 0, 0), False))
        for column, view in enumerate(rendered):
            left = column * panel
            page[top + title_px : top + title_px + panel, left : left + panel] = view.image(colours)
            texts.append((left + 8, top + title_px + 4, view.name, 10, (115, 115, 115), False))
        x, y = len(rendered) * panel + 10, top + title_px + 8
        for text, colour in legend_entries(count, classes, drop_empty=True):
            page[y : y + swatch, x : x + swatch] = 100  # a dark frame, as in the viewer
            page[y + 1 : y + swatch - 1, x + 1 : x + swatch - 1] = colour
            texts.append((x + swatch + 8, y - 1, text, 11, (0, 0, 0), False))
            y += 18
    if footer:
        texts.append((8, height - 18, footer, 11, (70, 70, 70), False))
    image = Image.fromarray(page)
    draw = ImageDraw.Draw(image)
    fonts: dict[tuple[int, bool], Any] = {}
    for x, y, text, size, fill, bold in texts:
        font = fonts.setdefault((size, bold), _font(size, bold))
        draw.text((x, y), text, fill=fill, font=font)
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG")


def write_preview(
    path: str | os.PathLike,
    points: np.ndarray,
    symmetries: Sequence[tuple[Sequence[np.ndarray], Sequence[np.ndarray] | None]],
    *,
    titles: Sequence[str] | None = None,
    max_panels: int = 12,
    max_points: int = 20000,
    elevation: float = 20.0,
    azimuth: float = -60.0,
) -> None:
    """One panel per symmetry, all from the same oblique view, as a PNG.

    Parameters
    ----------
    path : path
    points : (n, 3) float
        The cloud (y up, as PartNet shapes are).
    symmetries : sequence of (regions, grown)
        Per symmetry its detected regions and grown regions (or None).
    titles : sequence of str, optional
    max_panels : int
        Symmetries beyond this are not drawn (the JSON holds all of them).
    max_points : int
        Points drawn per panel (an even subsample beyond that).
    elevation, azimuth : float
        View angles in degrees.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from partsym.io.store import atomic_path

    points = np.asarray(points, dtype=np.float64)
    shown = list(symmetries)[:max_panels]
    n_panels = max(1, len(shown))
    columns = min(4, n_panels)
    rows = -(-n_panels // columns)
    figure = plt.figure(figsize=(3.2 * columns, 3.2 * rows), dpi=100)
    keep = np.arange(len(points))
    if len(points) > max_points:
        keep = np.linspace(0, len(points) - 1, max_points).astype(np.int64)
    # draw PartNet's y-up shapes with y as the vertical axis
    x, y, z = points[keep, 0], points[keep, 2], points[keep, 1]
    for panel in range(n_panels):
        axes = figure.add_subplot(rows, columns, panel + 1, projection="3d")
        if shown:
            regions, grown = shown[panel]
            colours, labels = region_colours(len(points), regions, grown)
            title = titles[panel] if titles else f"symmetry {panel}"
        else:
            colours, labels = np.tile(GREY, (len(points), 1)), np.full(len(points), -1)
            title = "no symmetry found"
        # grey first, coloured points on top
        order = np.argsort(labels[keep] >= 0, kind="stable")
        axes.scatter(
            x[order], y[order], z[order], c=colours[keep][order] / 255.0, s=1.5, linewidths=0
        )
        axes.view_init(elev=elevation, azim=azimuth)
        axes.set_box_aspect((1, 1, 1))
        limit = float(np.abs(points).max()) if len(points) else 1.0
        axes.set_xlim(-limit, limit)
        axes.set_ylim(-limit, limit)
        axes.set_zlim(-limit, limit)
        axes.set_axis_off()
        axes.set_title(title, fontsize=9)
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png")
    plt.close(figure)
