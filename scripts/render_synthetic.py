"""Render a few synthetic shapes to docs/images/synthetic_*.png.

Faces are coloured by constructed symmetry group; near-miss parts outside any group
are drawn in red, all other parts in grey. One image per category; the shape shown
is the first of the planned ones with the most symmetry groups and a near-miss.

Usage::

    python scripts/render_synthetic.py [--out docs/images] [--seed 0] [--candidates 16]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display needed

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from partsym.datasets import CATEGORIES, EXTRA_CATEGORIES, SyntheticShape, generate_shape, plan  # noqa: E402
from partsym.datasets.synthetic import category_key  # noqa: E402

GROUP_COLOURS = plt.get_cmap("tab10").colors[:3] + plt.get_cmap("tab10").colors[4:7] + \
    plt.get_cmap("tab10").colors[8:] + plt.get_cmap("Dark2").colors
NEAR_MISS_COLOUR = (0.84, 0.15, 0.16)  # tab:red, kept out of the group palette
OTHER_COLOUR = (0.72, 0.72, 0.72)
LIGHT = np.array([0.4, 0.8, 0.45]) / np.linalg.norm([0.4, 0.8, 0.45])


def pick_shape(category: str, seed: int, candidates: int) -> SyntheticShape:
    """The planned shape with a near-miss and the most groups (ties: lowest index)."""
    best, best_key = None, None
    for spec in plan([category], per_category=candidates, seed=seed):
        shape = generate_shape(spec)
        key = (bool(shape.near_misses), len(shape.groups))
        if best_key is None or key > best_key:
            best, best_key = shape, key
    return best


def render(shape: SyntheticShape, path: Path) -> None:
    """Draw one shape with per-face Lambert shading and a legend of its groups."""
    colour_of: dict[int, tuple] = {}
    legend = []
    for k, group in enumerate(shape.groups):
        colour = GROUP_COLOURS[k % len(GROUP_COLOURS)]
        for pid in group.part_ids:
            colour_of[pid] = colour
        legend.append(Patch(color=colour, label=f"{group.names[0]} x{len(group.part_ids)} "
                                                f"({group.kind})"))
    for near in shape.near_misses:
        for pid in near.part_ids:
            colour_of.setdefault(pid, NEAR_MISS_COLOUR)
        legend.append(Patch(color=NEAR_MISS_COLOUR, label=f"near-miss: {near.reason}"))

    polygons, colours = [], []
    for pid, part in shape.parts.items():
        mesh = part.mesh
        # y-up to matplotlib's z-up: (x, y, z) -> (x, -z, y), a proper rotation.
        vertices = mesh.vertices[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
        triangles = vertices[mesh.faces]
        normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        shade = 0.45 + 0.55 * np.clip(normals @ LIGHT, 0.0, 1.0)
        base = np.asarray(colour_of.get(pid, OTHER_COLOUR))
        polygons.append(triangles)
        colours.append(np.clip(shade[:, None] * base[None], 0.0, 1.0))
    triangles = np.concatenate(polygons)
    facecolours = np.concatenate(colours)
    rows = len(legend)
    figure = plt.figure(figsize=(6.0, 6.0 + 0.16 * rows), dpi=90)
    axes = figure.add_axes((0.0, 0.03 * rows / (1 + 0.027 * rows), 1.0,
                            0.92 - 0.03 * rows / (1 + 0.027 * rows)), projection="3d")
    # Edges in the face colour hide the hairline seams between adjacent triangles.
    axes.add_collection3d(Poly3DCollection(triangles, facecolors=facecolours,
                                           edgecolors=facecolours, linewidths=0.2))
    points = triangles.reshape(-1, 3)
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, (high - low).max() / 2
    for setter, c in zip((axes.set_xlim, axes.set_ylim, axes.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    axes.set_box_aspect((1, 1, 1))
    axes.view_init(elev=22, azim=-58)
    axes.set_axis_off()
    axes.set_title(f"{shape.spec.anno_id} ({shape.spec.category})", fontsize=10)
    if legend:
        figure.legend(handles=legend, loc="lower left", fontsize=7, ncol=1, frameon=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--candidates", type=int, default=16,
                        help="shapes planned per category to choose the shown one from")
    args = parser.parse_args(argv)
    for category in CATEGORIES + EXTRA_CATEGORIES:
        shape = pick_shape(category, args.seed, args.candidates)
        path = args.out / f"synthetic_{category_key(category)}.png"
        render(shape, path)
        print(f"{path}: {shape.spec.anno_id}, {len(shape.groups)} groups, "
              f"{len(shape.near_misses)} near-misses, {path.stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
