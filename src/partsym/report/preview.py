"""Colours and preview figures of detected symmetries.

Like the paper's figures: one colour per region of a symmetry, a dark shade for
the detected region and a light shade of the same hue for what growing added;
everything else light grey.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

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
