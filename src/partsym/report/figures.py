"""Benchmark figures as PNG: threshold sweeps, group renders, growth curves.

:func:`plot_sweep` plots a PSPSB threshold sweep (IoU, COV, pair F1 and #Models
against δ_sym); :func:`plot_group_panels` renders one ``(n, 3)`` cloud once per
panel, coloured by that panel's groups (ground truth vs SymCL vs SymML, from one
fixed oblique view); :func:`plot_growth_curves` plots each symmetry's max pairwise
d_ICP over the region-growing steps, with the growth bound (paper Fig. 6). All
render with Matplotlib's Agg backend, so no display is needed, and write atomically.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from partsym.constants import GROW_DELTA
from partsym.io.store import atomic_path


def plot_sweep(
    sweep: pd.DataFrame, path: str | os.PathLike, *, title: str = "PSPSB threshold sweep"
) -> None:
    """Plot a threshold sweep (IoU, COV, pair F1 and #Models vs δ_sym) to a PNG.

    Parameters
    ----------
    sweep : DataFrame
        As returned by :func:`sweep_thresholds`.
    path : path
        Output ``.png``, written atomically.
    title : str
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = sweep.sort_values("threshold")
    positive = data[data["threshold"] > 0]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for column, style in (("IoU", "-o"), ("COV", "-s"), ("pair_f1", "-^")):
        if column in positive:
            ax.plot(positive["threshold"], positive[column], style, ms=3, label=column)
    ax.set_xscale("log")
    ax.set_xlabel("δ_sym (part distance threshold)")
    ax.set_ylabel("score")
    ax.set_ylim(-0.02, 1.02)
    models = ax.twinx()
    models.plot(positive["threshold"], positive["n_models"], ":", color="grey", label="#Models")
    models.set_ylabel("#Models (calibration)")
    chosen: pd.Series | list[float] = (
        data.loc[data["chosen"].astype(bool), "threshold"] if "chosen" in data else []
    )
    for threshold in chosen:
        ax.axvline(threshold, color="black", lw=0.8, ls="--")
        ax.annotate(f"chosen {threshold:.3g}", (threshold, 0.02), rotation=90, fontsize=7)
    handles = ax.get_legend_handles_labels()
    more = models.get_legend_handles_labels()
    ax.legend(handles[0] + more[0], handles[1] + more[1], fontsize=7, loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


# Tab10 without grey, which marks the points of no group.
_GROUP_COLOURS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
)


_UNGROUPED = "#d0d0d0"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | os.PathLike) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    _pyplot().close(fig)
    return Path(path)


def _view_coordinates(points: np.ndarray, up: str) -> np.ndarray:
    # Matplotlib's 3D axes have z up; PartNet and the synthetic set have y up.
    order = {"x": (1, 2, 0), "y": (0, 2, 1), "z": (0, 1, 2)}[up]
    return points[:, order]


def _point_colours(n: int, groups: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Per point a colour index (-1: no group); a point in several groups takes the first."""
    label = np.full(n, -1, dtype=np.int64)
    for g, members in enumerate(groups):
        members = np.asarray(members, dtype=np.int64).reshape(-1)
        members = members[(members >= 0) & (members < n)]
        free = members[label[members] < 0]
        label[free] = g
    colours = np.array([_UNGROUPED, *_GROUP_COLOURS], dtype=object)
    return label, colours[np.where(label < 0, 0, 1 + label % len(_GROUP_COLOURS))]


def plot_group_panels(
    points: np.ndarray,
    panels: Mapping[str, Sequence],
    path: str | os.PathLike,
    *,
    title: str | None = None,
    up: str = "y",
    elevation: float = 20.0,
    azimuth: float = -60.0,
    max_points: int = 4096,
    point_size: float = 2.0,
) -> Path:
    """Render one cloud several times, coloured by the groups of each panel.

    For the "GT vs SymCL vs SymML" figures: every panel shows the same points
    from the same fixed oblique view, each group in its own colour, points of
    no group in light grey. Overlapping groups (allowed in predictions) show
    the first group's colour.

    Parameters
    ----------
    points : (n, 3) float
        The evaluation cloud (IoU points for PSPSB, the sampled cloud for PSB).
    panels : mapping of str to sequence of (k_i,) int
        Panel title -> groups as point indices, e.g. ``{"GT": ..., "SymCL": ...}``.
    path : path
        Output ``.png``.
    title : str, optional
    up : {"x", "y", "z"}
        The shape's up axis (PartNet: ``y``).
    elevation, azimuth : float
        Camera angles in degrees (fixed, so figures are comparable).
    max_points : int
        Points drawn at most (an evenly strided subset, the same for all panels).
    point_size : float

    Returns
    -------
    Path
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {points.shape}")
    if up not in ("x", "y", "z"):
        raise ValueError(f"up must be x, y or z, got {up!r}")
    if not panels:
        raise ValueError("need at least one panel")
    plt = _pyplot()
    shown = np.arange(len(points))
    if len(points) > max_points:
        shown = np.linspace(0, len(points) - 1, max_points).astype(np.int64)
    xyz = _view_coordinates(points, up)
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-9)
    fig = plt.figure(figsize=(3.2 * len(panels), 3.4), dpi=110)
    for k, (name, groups) in enumerate(panels.items()):
        ax = fig.add_subplot(1, len(panels), k + 1, projection="3d")
        label, colours = _point_colours(len(points), groups)
        # grey first so that grouped points are drawn on top
        order = shown[np.argsort(label[shown] >= 0, kind="stable")]
        ax.scatter(*xyz[order].T, c=list(colours[order]), s=point_size, depthshade=False, lw=0)
        ax.view_init(elev=elevation, azim=azimuth)
        for axis, c in zip("xyz", centre, strict=True):
            getattr(ax, f"set_{axis}lim")(c - half, c + half)
        ax.set_box_aspect((1, 1, 1), zoom=1.3)
        ax.set_axis_off()
        count = f"{len(groups)} group" + ("" if len(groups) == 1 else "s")
        ax.set_title(f"{name} ({count})", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_growth_curves(
    curves: Mapping[str, Sequence[float]] | Sequence[Sequence[float]],
    path: str | os.PathLike,
    *,
    bound: float = GROW_DELTA,
    steps: Mapping[str, Sequence[float]] | Sequence[Sequence[float]] | None = None,
    chosen: Mapping[str, float] | Sequence[float] | None = None,
    xlabel: str = "growth step",
    title: str = "Region growing",
) -> Path:
    """d_ICP of each symmetry over the region-growing steps (paper Fig. 6).

    Parameters
    ----------
    curves : mapping of str to (k,) float, or sequence of them
        Per symmetry, the largest pairwise d_ICP of its regions at each
        evaluated step (``partsym.grow.Growth.curve``).
    path : path
        Output ``.png``.
    bound : float
        The growth bound (``detect.grow_delta``, paper 0.01), drawn dashed.
    steps : like ``curves``, optional
        The x value of each curve point (``Growth.evaluated``, or δ_d);
        default ``0 .. k-1``.
    chosen : mapping of str to float, or sequence, optional
        Per symmetry the chosen step (``Growth.step``), marked with a dot;
        default the last point within ``bound``.
    xlabel, title : str

    Returns
    -------
    Path
    """
    if not isinstance(curves, Mapping):
        curves = {f"Symmetry {i + 1}": c for i, c in enumerate(curves)}
    names = list(curves)
    if steps is not None and not isinstance(steps, Mapping):
        steps = dict(zip(names, steps, strict=True))
    if chosen is not None and not isinstance(chosen, Mapping):
        chosen = dict(zip(names, chosen, strict=True))
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.8), dpi=110)
    for k, name in enumerate(names):
        values = np.asarray(curves[name], dtype=np.float64)
        x = np.arange(len(values)) if steps is None else np.asarray(steps[name], float)
        if x.shape != values.shape:
            raise ValueError(f"{name}: {len(x)} steps for {len(values)} curve values")
        colour = _GROUP_COLOURS[k % len(_GROUP_COLOURS)]
        ax.plot(x, values, "-", marker=".", color=colour, lw=1.2, ms=4, label=name)
        if chosen is not None and name in chosen:
            at = np.flatnonzero(x == chosen[name])
        else:
            at = np.flatnonzero(values <= bound)[-1:]
        if len(at):
            ax.plot(x[at[-1]], values[at[-1]], "o", color=colour, ms=6)
    ax.axhline(bound, color="black", ls="--", lw=0.8, label=f"bound {bound:g}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("max pairwise d_ICP")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)
