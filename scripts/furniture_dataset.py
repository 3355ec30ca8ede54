"""The furniture dataset's selection, split and debris, measured on the libraries.

    .venv/bin/python scripts/furniture_dataset.py --mapping     # every chosen model
    .venv/bin/python scripts/furniture_dataset.py --debris      # the part-share threshold
    .venv/bin/python scripts/furniture_dataset.py --excluded    # names a rule matched, left out

``--mapping`` prints, per PartNet category, each model the catalogs map to it (shape
id, library, English name, catalog category, split, parts, components, debris share
of the surface, anisotropy of the catalog size) and the counts per split. ``--debris`` cuts every chosen model into
connected components and prints, for a range of part-share thresholds, what
:data:`partsym.datasets.furniture.MIN_PART_SHARE` decides: the parts per model
(median, 90th percentile, largest), the models with more than 30 and more than 64
parts, and the share of the surface in debris (median, 90th percentile, largest).
``--excluded`` lists the catalog names that a category rule matched and
:data:`~partsym.datasets.furniture.EXCLUDED_NAMES` left out.
Reads the archives (Debian's sweethome3d-furniture, ``bash scripts/system-deps.sh
--furniture``) and nothing else; about 10 s.
"""

from __future__ import annotations

import argparse
import collections
import re

import numpy as np

from partsym.datasets import furniture
from partsym.datasets.sh3d import ARCHIVE_DIR, archive_path, load_model

THRESHOLDS = (0.0, 0.001, 0.002, 0.005, 0.01, 0.02)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mapping", action="store_true")
    parser.add_argument("--debris", action="store_true")
    parser.add_argument("--excluded", action="store_true")
    parser.add_argument("--archives", default=str(ARCHIVE_DIR))
    args = parser.parse_args()
    specs = furniture.plan(args.archives)
    models = {}
    if args.mapping or args.debris:
        for spec in specs:
            placed = load_model(archive_path(spec.entry.library, args.archives), spec.entry)
            models[spec.anno_id] = placed
    if args.mapping:
        for category in furniture.CATEGORIES:
            chosen = [s for s in specs if s.category == category]
            counts = collections.Counter(s.split for s in chosen)
            print(f"\n{category}: {len(chosen)} models "
                  f"(train {counts['train']}, val {counts['val']}, test {counts['test']})")  # fmt: skip
            for spec in chosen:
                placed = models[spec.anno_id]
                parts = furniture.split_parts(placed.vertices, placed.faces)
                print(
                    f"  {spec.anno_id:34s} {spec.entry.library:16s} {spec.entry.name:24s} "
                    f"{spec.entry.category:14s} {spec.split:5s} parts {len(parts.part_shares):3d} "
                    f"of {parts.components:4d} components, debris {100 * parts.debris_share:5.1f} %, "
                    f"anisotropy {placed.anisotropy:.3f}"
                )
        largest = max(models.values(), key=lambda m: m.anisotropy).anisotropy
        print(f"\nlargest anisotropy of the catalog sizes: {largest:.2f}")
    if args.debris:
        print(f"\n{len(models)} models; part-share threshold (current {furniture.MIN_PART_SHARE}):")
        print("threshold  parts median  p90  max  >30  >64  debris share median  p90    max")
        for threshold in THRESHOLDS:
            cut = [
                furniture.split_parts(m.vertices, m.faces, min_share=threshold)
                for m in models.values()
            ]
            parts = np.array([len(c.part_shares) for c in cut])
            debris = np.array([c.debris_share for c in cut])
            print(
                f"{threshold:9.3f}  {np.median(parts):12.0f} {np.percentile(parts, 90):4.0f} "
                f"{parts.max():4d} {int((parts > 30).sum()):4d} {int((parts > 64).sum()):4d}  "
                f"{100 * np.median(debris):18.2f} % {100 * np.percentile(debris, 90):5.2f} % "
                f"{100 * debris.max():5.1f} %"
            )
    if args.excluded:
        for row in furniture.category_mapping(args.archives):
            name = row["name"].lower()
            rule = any(re.search(pattern, name) for _, pattern, _ in furniture.CATEGORY_RULES)
            if rule and row["category"] is None:
                print(f"  {row['library']:16s} {row['name']:28s} {row['catalog_category']}")


if __name__ == "__main__":
    main()
