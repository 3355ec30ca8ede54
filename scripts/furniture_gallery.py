"""The furniture dataset seen by a person: renders of parts and ground-truth groups,
the written groups against the protocol's, and the δ_sym gap figure.

Run after the furniture run's annotate stage (``results/furniture/annotate_*.csv``,
part of ``results/furniture/report.md``)::

    .venv/bin/python scripts/furniture_gallery.py                 # everything below
    .venv/bin/python scripts/furniture_gallery.py --gallery bs0_oakchair scopia_chair

* ``--gallery SID ...`` (default: every model of ``scripts/furniture_groups.yaml``):
  one PNG per model in ``results/furniture/gallery/<sid>.png``. Top row: each part
  in its own colour with its number, three views; middle row: the groups written
  by hand; bottom row: the protocol's groups (connected components of part
  d_ICP <= δ_sym), each group one colour, parts in no group grey.
* the agreement of the protocol's groups with the written ones (pooled pairwise
  precision and recall per category, and every model where they differ, with the
  part pairs in question and their d_ICP), printed and written to
  ``results/furniture/groups_agreement.md``;
* the gap figure ``results/furniture/delta_sym_gap.png``: per category, the
  density of log10 part-pair d_ICP of the train+val models (those δ_sym is chosen
  on) and of the test models, and the chosen δ_sym.

The written groups are part numbers of the builder (``part_003`` is 3); the file
names the builder version it was written for, and the script refuses another.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, ImageDraw

from partsym.annotate.groups import gap_threshold, pair_distances, pair_scores
from partsym.config import load_config
from partsym.datasets import furniture
from partsym.datasets.index import category_slug
from partsym.io.artefacts import load_part_set, read_ground_truth
from partsym.io.partnet import load_partnet_shape
from partsym.report.figures import _pyplot
from partsym.report.preview import GREY, _font, _hue
from partsym.report.render import render_views
from partsym.workflow.keys import cache_keys

REPO = Path(__file__).resolve().parents[1]
WRITTEN = REPO / "scripts" / "furniture_groups.yaml"
CONFIGS = (REPO / "config" / "config.yaml", REPO / "config" / "furniture.yaml")


def run_paths() -> dict[str, Path]:
    """The furniture run's dataset root, part stores and ground-truth records."""
    config = load_config(*CONFIGS).to_dict()
    keys = cache_keys(config)
    cache = REPO / "results" / "cache"
    return {
        "root": cache / "data" / keys["data"] / "root",
        "parts": cache / "parts" / keys["parts"],
        "gt": cache / "gt" / keys["gt"],
        "out": REPO / "results" / config["run"],
    }


def read_written(path: Path = WRITTEN) -> dict[str, list[list[int]]]:
    """The groups written by hand: sid -> groups of part numbers (each sorted)."""
    record = yaml.safe_load(path.read_text())
    if record.get("builder_version") != furniture.FURNITURE_VERSION:
        raise SystemExit(
            f"{path}: written for builder version {record.get('builder_version')}, "
            f"the builder is version {furniture.FURNITURE_VERSION}: look at the models again"
        )
    return {
        sid: sorted(sorted(g) for g in entry["groups"]) for sid, entry in record["models"].items()
    }


def _colours(labels: np.ndarray) -> np.ndarray:
    """(f, 3) uint8: label k >= 0 in hue k, -1 grey."""
    out = np.tile(np.asarray(GREY, dtype=np.uint8), (len(labels), 1))
    for label in np.unique(labels[labels >= 0]):
        out[labels == label] = np.round(_hue(int(label))).astype(np.uint8)
    return out


def group_labels(n_parts: int, groups: list[list[int]]) -> np.ndarray:
    """Group index of every part, -1 for parts in no group."""
    labels = np.full(n_parts, -1)
    for index, group in enumerate(groups):
        labels[group] = index
    return labels


def gallery_image(
    sid: str, paths: dict, written: list[list[int]] | None, size: int = 360
) -> Image.Image:
    """Rows of four views: parts numbered, written groups, protocol groups."""
    shape = load_partnet_shape(paths["root"] / "data_v0" / sid)
    truth = read_ground_truth(paths["gt"] / f"{sid}.json")
    n_parts = len(shape.part_names)
    views = render_views(
        shape.vertices, shape.faces, ("oblique", "front", "side", "top"), size=size
    )
    rows = [("parts", np.arange(n_parts))]
    if written is not None:
        rows.append(("written groups", group_labels(n_parts, written)))
    rows.append(
        (
            f"protocol groups (δ_sym {truth['delta_sym']:.4f})",
            group_labels(n_parts, truth["groups"]),
        )
    )
    header = 22
    canvas = Image.new("RGB", (4 * size, len(rows) * (size + header) + header), "white")
    draw = ImageDraw.Draw(canvas)
    font, small = _font(14, bold=True), _font(11)
    draw.text((4, 3), f"{sid}  ({n_parts} parts)", fill="black", font=font)
    for r, (title, part_label) in enumerate(rows):
        top = header + r * (size + header)
        draw.text((4, top + 3), title, fill="black", font=small)
        face_colours = _colours(part_label[shape.face_part])
        for v, view in enumerate(views):
            canvas.paste(Image.fromarray(view.image(face_colours)), (v * size, top + header))
            if r == 0:  # number every visible part at the centre of its pixels
                part_pixels = np.where(view.face >= 0, shape.face_part[view.face], -1)
                s = view.supersample
                for part in range(n_parts):
                    ys, xs = np.nonzero(part_pixels == part)
                    if len(xs) < 4 * s * s:
                        continue
                    # the visible pixel nearest the centre of them, so a ring's
                    # number sits on the ring
                    k = int(np.argmin((xs - xs.mean()) ** 2 + (ys - ys.mean()) ** 2))
                    x, y = xs[k] / s + v * size, ys[k] / s + top + header
                    box = draw.textbbox((x, y), str(part), font=small, anchor="mm")
                    draw.rectangle(box, fill="white")
                    draw.text((x, y), str(part), fill="black", font=small, anchor="mm")
    return canvas


def part_legend(sid: str, paths: dict) -> list[str]:
    """Per part: share of the surface, centre and extent (cm; x right, y up, z front)."""
    shape = load_partnet_shape(paths["root"] / "data_v0" / sid)
    corners = shape.vertices[shape.faces]
    area = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    lines = []
    for part in range(len(shape.part_names)):
        mask = shape.face_part == part
        points = corners[mask].reshape(-1, 3) * 100
        low, high = points.min(axis=0), points.max(axis=0)
        lines.append(
            f"  {part:3d}  {100 * area[mask].sum() / area.sum():5.1f} %  centre "
            + " ".join(f"{c:6.1f}" for c in (low + high) / 2)
            + "  size "
            + " ".join(f"{e:5.1f}" for e in high - low)
        )
    return lines


def agreement(written: dict[str, list[list[int]]], paths: dict) -> tuple[list[str], dict]:
    """Pooled pair precision / recall of the protocol against the written groups."""
    lines = ["| category | models | pairs written | precision | recall |", "|---|---|---|---|---|"]
    details, per_category = [], {}
    for sid, groups in sorted(written.items()):
        truth = read_ground_truth(paths["gt"] / f"{sid}.json")
        matrix = load_part_set(paths["parts"] / f"{sid}.npz").matrix
        scores = pair_scores(truth["groups"], groups)
        per_category.setdefault(truth["category"], []).append((sid, scores))
        if scores.false_positive or scores.false_negative:
            written_pairs = {p for g in groups for p in itertools.combinations(g, 2)}
            found_pairs = {p for g in truth["groups"] for p in itertools.combinations(g, 2)}

            def shown(pairs: set, m=matrix) -> str:
                return ", ".join(f"{i}-{j} ({m[i, j]:.4f})" for i, j in sorted(pairs)[:6]) + (
                    " ..." if len(pairs) > 6 else ""
                )

            details.append(
                f"- `{sid}` ({truth['category']}, δ_sym {truth['delta_sym']:.4f}): "
                f"written not found: {shown(written_pairs - found_pairs) or 'none'}; "
                f"found not written: {shown(found_pairs - written_pairs) or 'none'}"
            )
    totals = {}
    for category in [c for c in furniture.CATEGORIES if c in per_category] + ["all"]:
        rows = per_category.get(category) or [r for rs in per_category.values() for r in rs]
        total = sum((s for _, s in rows[1:]), rows[0][1])
        totals[category] = total
        pairs = total.true_positive + total.false_negative
        lines.append(
            f"| {category} | {len(rows)} | {pairs} | {total.precision:.2f} | {total.recall:.2f} |"
        )
    return lines + ["", *details], totals


def gap_figure(paths: dict, output: Path) -> list[str]:
    """Density of log10 part-pair d_ICP per category, train+val and test, with δ_sym."""
    plt = _pyplot()
    specs = furniture.plan()
    fig, axes = plt.subplots(1, len(furniture.CATEGORIES), figsize=(18, 3.4), sharey=False)
    lines = ["| category | pairs (train+val) | δ_sym | pairs ≤ δ_sym | pairs in (δ_sym, 2 δ_sym] |",
             "|---|---|---|---|---|"]  # fmt: skip
    for axis, category in zip(axes, furniture.CATEGORIES, strict=True):
        sets = {
            name: [load_part_set(paths["parts"] / f"{s.anno_id}.npz") for s in specs
                   if s.category == category and (s.split == "test") == (name == "test")]
            for name in ("train+val", "test")
        }  # fmt: skip
        calibration = pair_distances(sets["train+val"])
        delta, curve = gap_threshold(calibration)
        chosen = json.loads(
            (paths["gt"] / "delta" / f"{category_slug(category)}.json").read_text()
        )["delta_sym"]
        bins = np.linspace(-4.0, 0.0, 65)
        for name, colour in (("train+val", "tab:blue"), ("test", "tab:orange")):
            values = pair_distances(sets[name])
            values = values[values > 0]
            axis.hist(np.log10(values), bins=bins, histtype="step", color=colour,
                      label=f"{name} ({len(values)} pairs)")  # fmt: skip
        axis.axvline(np.log10(chosen), color="black", linestyle="--", label=f"δ_sym {chosen:.4f}")
        axis.set_title(category)
        axis.set_xlabel("log10 part-pair d_ICP")
        axis.legend(fontsize=7)
        near = int(((calibration > chosen) & (calibration <= 2 * chosen)).sum())
        lines.append(
            f"| {category} | {len(calibration)} | {chosen:.5f} | {int((calibration <= chosen).sum())} | {near} |"
        )
        assert abs(delta - chosen) <= 1e-12 * chosen, (category, delta, chosen)
    axes[0].set_ylabel("part pairs")
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gallery", nargs="*", default=None, help="model ids to render")
    parser.add_argument("--no-figure", action="store_true", help="skip the gap figure")
    parser.add_argument(
        "--legend", action="store_true", help="print each part's area share, centre and size"
    )
    args = parser.parse_args()
    paths = run_paths()
    written = read_written() if WRITTEN.exists() else {}
    sids = args.gallery if args.gallery else sorted(written)
    gallery = paths["out"] / "gallery"
    gallery.mkdir(parents=True, exist_ok=True)
    for sid in sids:
        gallery_image(sid, paths, written.get(sid)).save(gallery / f"{sid}.png")
    print(f"{len(sids)} renders in {gallery}")
    if args.legend:
        for sid in sids:
            print(sid)
            print("\n".join(part_legend(sid, paths)))
    if written:
        lines, _ = agreement(written, paths)
        text = "\n".join(lines)
        (paths["out"] / "groups_agreement.md").write_text(text + "\n")
        print(text)
    if not args.no_figure:
        table = gap_figure(paths, paths["out"] / "delta_sym_gap.png")
        print("\n".join(table))
        print(f"figure: {paths['out'] / 'delta_sym_gap.png'}")


if __name__ == "__main__":
    main()
