"""Real furniture: artist-made Sweet Home 3D models in PartNet's layout.

The models come from three libraries of Debian's ``sweethome3d-furniture``
(:data:`LIBRARIES`: ``BlendSwap-CC-0``, ``BlendSwap-CC-BY``, ``Scopia``; read by
:mod:`partsym.datasets.sh3d`). A model enters the dataset when its catalog name
matches one of :data:`CATEGORY_RULES` (PartNet's Chair, Table, StorageFurniture,
Bed and Lamp) and none of :data:`EXCLUDED_NAMES`; :func:`category_mapping` lists
what maps where.

A model's parts are the connected components of its triangles after coincident
vertices are merged (:func:`split_parts`), so a triangle soup becomes its pieces.
A component holding less than :data:`MIN_PART_SHARE` of the model's surface is
debris (a screw, a cap, a stray triangle): it is merged into the nearest kept part,
so the surface stays the artist's whole model while the part list holds only the
pieces a person would name.

:func:`plan` lists the shapes from the catalogs alone (no geometry), with a fixed
seeded split of about a third test (:data:`SPLIT_FRACTIONS`); :func:`write_dataset`
writes ``data_v0/<sid>/objs/*.obj``, ``result_after_merging.json``, ``meta.json``,
``provenance.json`` and ``licence.txt`` per shape,
``stats/train_val_test_split/<Category>.<split>.json``, and a ``provenance.json``
and ``ATTRIBUTION.md`` for the whole set. No mesh of it is committed: the
workflow builds it into its cache (``dataset.kind: furniture``).
"""

from __future__ import annotations

import json
import os
import re
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from partsym.datasets.sh3d import (
    ARCHIVE_DIR,
    LIBRARY_LICENCES,
    CatalogEntry,
    archive_path,
    file_digest,
    load_model,
    model_licence_text,
    read_catalog,
    read_member,
)
from partsym.errors import InputError
from partsym.io.store import atomic_path

__all__ = [
    "BUILD_PARAMS",
    "CATEGORIES",
    "CATEGORY_RULES",
    "EXCLUDED_NAMES",
    "FURNITURE_VERSION",
    "LIBRARIES",
    "MIN_PART_SHARE",
    "FurnitureSpec",
    "ModelParts",
    "build_shape",
    "category_mapping",
    "classify",
    "plan",
    "split_parts",
    "write_dataset",
]

#: The libraries used, and no others (their licences allow redistribution with
#: attribution or none; the other two of the package are left out on purpose).
LIBRARIES = ("BlendSwap-CC-0", "BlendSwap-CC-BY", "Scopia")

#: Short prefixes of the shape ids, one per library.
LIBRARY_PREFIX = {"BlendSwap-CC-0": "bs0", "BlendSwap-CC-BY": "bsby", "Scopia": "scopia"}

CATEGORIES = ("Chair", "Table", "StorageFurniture", "Bed", "Lamp")

#: (PartNet category, regular expression on the lower-case English name, catalog
#: categories allowed or None for any), tried in order; the first match wins, so
#: "table lamp" is a Lamp and "bedside table" storage furniture.
CATEGORY_RULES: tuple[tuple[str, str, frozenset[str] | None], ...] = (
    ("Lamp", r"\b(lamp|light|lantern|chandelier)\b", frozenset({"Lights"})),
    (
        "StorageFurniture",
        r"\b(bookcase|shelves|wardrobe|cupboard|cabinet|dresser|chest|locker|tv stand"
        r"|bedside table)\b",
        None,
    ),
    ("Bed", r"\b(bed|crib|futon)\b", frozenset({"Bedroom"})),
    ("Table", r"\b(table|desk)\b", None),
    ("Chair", r"\b(chair|armchair|stool)\b", None),
)

#: Names that match a rule but are no PartNet furniture of that category: game
#: tables, a fan, a freezer, a wheelchair, a candle, bedding, and the two baby and
#: dressing tables whose parts are a cabinet's.
EXCLUDED_NAMES = (
    r"\b(pool table|football table|table tennis|changing table|dressing table|table fan"
    r"|chest freezer|wheelchair|candle|air mattress|sleeping bag)\b"
)

#: A component with less than this share of the model's surface is debris, merged
#: into the nearest kept part. At 0.5 % the median model has no debris and the
#: 90th percentile 2 % of its surface (``scripts/furniture_dataset.py --debris``).
MIN_PART_SHARE = 0.005

#: Coincident vertices: closer than this fraction of the bounding-box diagonal.
MERGE_TOLERANCE = 1e-6

#: (train, val, test) shares of each category (test about a third).
SPLIT_FRACTIONS = (0.57, 0.10, 0.33)

#: Bump when what the builder writes changes meaning (the data cache key holds it).
FURNITURE_VERSION = 1

#: What the built dataset depends on besides the config: hashed into the data key.
BUILD_PARAMS = {
    "version": FURNITURE_VERSION,
    "libraries": list(LIBRARIES),
    "min_part_share": MIN_PART_SHARE,
    "merge_tolerance": MERGE_TOLERANCE,
    "split_fractions": list(SPLIT_FRACTIONS),
}


@dataclass(frozen=True)
class FurnitureSpec:
    """A model chosen for the dataset, known from its catalog entry alone.

    Attributes
    ----------
    anno_id : str
        ``<library prefix>_<model folder>``, lower case (``bs0_oakchair``).
    category : str
        The PartNet category.
    split : str
    entry : CatalogEntry
    """

    anno_id: str
    category: str
    split: str
    entry: CatalogEntry


@dataclass
class ModelParts:
    """A model cut into parts.

    Attributes
    ----------
    vertices : (n, 3) float64
        Merged vertices, metres, Y up.
    faces : (m, 3) int64
        Faces of positive area.
    face_part : (m,) int64
        Kept part per face, parts ordered by decreasing area.
    components : int
        Connected components before debris was merged.
    debris : int
        Components merged into a kept part.
    debris_share : float
        Their share of the surface.
    part_shares : (P,) float64
        Each kept part's share of the surface (debris included).
    obj_digest : str
        SHA-256 of the OBJ it was read from (``""`` for arrays).
    anisotropy : float
        :attr:`partsym.datasets.sh3d.PlacedModel.anisotropy` of the model.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray
    components: int
    debris: int
    debris_share: float
    part_shares: np.ndarray
    obj_digest: str = ""
    anisotropy: float = 0.0


def classify(entry: CatalogEntry) -> str | None:
    """The PartNet category of a catalog entry, or ``None`` when it is none of them."""
    name = entry.name.lower()
    if re.search(EXCLUDED_NAMES, name):
        return None
    for category, pattern, catalog_categories in CATEGORY_RULES:
        if re.search(pattern, name) and (
            catalog_categories is None or entry.category in catalog_categories
        ):
            return category
    return None


def _anno_id(entry: CatalogEntry) -> str:
    folder = entry.model_folder.rsplit("/", 1)[-1]
    slug = re.sub(r"[^a-z0-9]+", "_", folder.lower()).strip("_")
    return f"{LIBRARY_PREFIX[entry.library]}_{slug}"


def _assign_splits(ids: list[str], category: str, seed: int) -> dict[str, str]:
    """A seeded permutation of a category's ids cut by :data:`SPLIT_FRACTIONS`."""
    ordered = sorted(ids)
    rng = np.random.default_rng([seed, zlib.crc32(category.encode())])
    order = rng.permutation(len(ordered))
    n_test = int(round(SPLIT_FRACTIONS[2] * len(ordered)))
    n_val = int(round(SPLIT_FRACTIONS[1] * len(ordered)))
    splits = {}
    for rank, index in enumerate(order):
        splits[ordered[index]] = (
            "test" if rank < n_test else "val" if rank < n_test + n_val else "train"
        )
    return splits


def plan(
    archive_dir: str | os.PathLike = ARCHIVE_DIR,
    categories: Iterable[str] = CATEGORIES,
    seed: int = 0,
) -> list[FurnitureSpec]:
    """The dataset's shapes from the catalogs alone (cheap: no geometry is read).

    Parameters
    ----------
    archive_dir : path
        Folder holding ``<library>.sh3f`` for each of :data:`LIBRARIES`.
    categories : iterable of str
        PartNet categories to keep.
    seed : int
        Seed of the split.

    Returns
    -------
    list of FurnitureSpec
        Sorted by category (as given), then anno_id.
    """
    categories = list(categories)
    unknown = sorted(set(categories) - set(CATEGORIES))
    if unknown:
        raise InputError(None, f"furniture has no category {unknown}; known: {list(CATEGORIES)}")
    chosen: dict[str, tuple[str, CatalogEntry]] = {}
    for library in LIBRARIES:
        for entry in read_catalog(archive_path(library, archive_dir)):
            category = classify(entry)
            if category is None or category not in categories:
                continue
            anno_id = _anno_id(entry)
            if anno_id in chosen:
                raise InputError(
                    archive_path(library, archive_dir), f"two models map to the id {anno_id}"
                )
            chosen[anno_id] = (category, entry)
    specs = []
    for category in categories:
        ids = [a for a, (c, _) in chosen.items() if c == category]
        splits = _assign_splits(ids, category, seed)
        specs += [FurnitureSpec(a, category, splits[a], chosen[a][1]) for a in sorted(ids)]
    return specs


def category_mapping(archive_dir: str | os.PathLike = ARCHIVE_DIR) -> list[dict]:
    """Every catalog entry of :data:`LIBRARIES` with the category it maps to (or None)."""
    rows = []
    for library in LIBRARIES:
        for entry in read_catalog(archive_path(library, archive_dir)):
            rows.append(
                {
                    "library": library,
                    "name": entry.name,
                    "catalog_category": entry.category,
                    "model": entry.model,
                    "category": classify(entry),
                }
            )
    return rows


# ------------------------------------------------------------------ geometry
def split_parts(
    vertices: np.ndarray,
    faces: np.ndarray,
    min_share: float = MIN_PART_SHARE,
    tolerance: float = MERGE_TOLERANCE,
) -> ModelParts:
    """Cut a mesh into connected components and merge the debris into kept parts.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    min_share : float
        Components with a smaller share of the total area are debris.
    tolerance : float
        Vertices closer than ``tolerance`` times the bounding-box diagonal are one.

    Returns
    -------
    ModelParts
        Parts ordered by decreasing area (ties by centroid), so the same mesh
        always gives the same part numbers.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    if not diagonal > 0:
        raise InputError(None, "has no extent")
    quantised = np.round(vertices / (tolerance * diagonal)).astype(np.int64)
    unique, first, inverse = np.unique(quantised, axis=0, return_index=True, return_inverse=True)
    merged = vertices[first]
    faces = inverse.reshape(-1)[faces]
    area = 0.5 * np.linalg.norm(
        np.cross(
            merged[faces[:, 1]] - merged[faces[:, 0]], merged[faces[:, 2]] - merged[faces[:, 0]]
        ),
        axis=1,
    )
    keep = (
        (area > 0)
        & (faces[:, 0] != faces[:, 1])
        & (faces[:, 1] != faces[:, 2])
        & (faces[:, 0] != faces[:, 2])
    )
    faces, area = faces[keep], area[keep]
    if len(faces) == 0:
        raise InputError(None, "no triangle of positive area")
    n = len(unique)
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    count, vertex_label = connected_components(graph, directed=False)
    face_label = vertex_label[faces[:, 0]]
    # Number the components that hold faces, by decreasing area, then centroid.
    present = np.unique(face_label)
    component_area = np.bincount(face_label, weights=area, minlength=count)[present]
    centres = merged[faces].mean(axis=1)
    centroid = np.stack(
        [np.bincount(face_label, weights=centres[:, k] * area, minlength=count)[present]
         for k in range(3)], axis=1,
    ) / component_area[:, None]  # fmt: skip
    order = np.lexsort((*np.round(centroid.T[::-1], 9), -np.round(component_area / area.sum(), 12)))
    rank = np.empty(count, dtype=np.int64)
    rank[present[order]] = np.arange(len(present))
    component = rank[face_label]
    shares = component_area[order] / area.sum()
    kept = shares >= min_share
    if not kept.any():  # nothing big enough: the largest component is the part
        kept[0] = True
    n_kept = int(kept.sum())  # the kept components are the first n_kept (sorted by area)
    part = component.copy()
    debris = ~kept[component]
    if debris.any():
        kept_faces = np.flatnonzero(~debris)
        tree = cKDTree(merged[faces[kept_faces]].reshape(-1, 3))
        for index in np.flatnonzero(~kept):
            members = np.flatnonzero(component == index)
            points = merged[np.unique(faces[members])]
            distance, nearest = tree.query(points)
            host = kept_faces[nearest[int(np.argmin(distance))] // 3]
            part[members] = component[host]
    used = np.unique(faces)
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return ModelParts(
        vertices=merged[used],
        faces=remap[faces],
        face_part=part,
        components=len(present),
        debris=int((~kept).sum()),
        debris_share=float(shares[~kept].sum()),
        part_shares=np.bincount(part, weights=area, minlength=n_kept) / area.sum(),
    )


def build_shape(archive: str | os.PathLike, entry: CatalogEntry) -> ModelParts:
    """Load one catalog entry and cut it into parts (:func:`split_parts`)."""
    model = load_model(archive, entry)
    try:
        parts = split_parts(model.vertices, model.faces)
    except InputError as error:
        raise InputError(f"{archive}:{entry.model}", error.problem) from None
    parts.obj_digest = model.obj_digest
    parts.anisotropy = model.anisotropy
    return parts


# ------------------------------------------------------------------ writing
def _obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    vertices = np.round(vertices, 6) + 0.0  # + 0.0 turns -0.0 into 0.0
    return ("v %.6f %.6f %.6f\n" * len(vertices)) % tuple(vertices.ravel()) + (
        "f %d %d %d\n" * len(faces)
    ) % tuple((faces + 1).ravel())


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path) as temporary:
        Path(temporary).write_text(text, encoding="utf-8", newline="\n")


def _json(value: object) -> str:
    return json.dumps(value, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def attribution(entry: CatalogEntry) -> str:
    """One line crediting a model: name, author, library, licence."""
    licence = LIBRARY_LICENCES[entry.library]
    return f'"{entry.name}" by {entry.creator or "unknown"} ({entry.library}, {licence})'


def write_shape(
    spec: FurnitureSpec, root: str | os.PathLike, archive: str | os.PathLike, archive_digest: str
) -> dict:
    """Build and write one model under ``root/data_v0/<anno_id>/``; returns its provenance."""
    entry = spec.entry
    parts = build_shape(archive, entry)
    directory = Path(root) / "data_v0" / spec.anno_id
    objs = directory / "objs"
    objs.mkdir(parents=True, exist_ok=True)
    names = []
    children = []
    for index in range(len(parts.part_shares)):
        name = f"part_{index:03d}"
        selected = parts.faces[parts.face_part == index]
        used, local = np.unique(selected, return_inverse=True)
        _write_text(objs / f"{name}.obj", _obj_text(parts.vertices[used], local.reshape(-1, 3)))
        names.append(f"{name}.obj")
        children.append({"id": index + 1, "name": "part", "text": f"part {index}", "objs": [name]})
    for stale in objs.glob("*.obj"):
        if stale.name not in names:
            stale.unlink()
    hierarchy = {
        "id": 0,
        "name": spec.category.lower(),
        "text": spec.category,
        "children": children,
    }
    _write_text(directory / "result_after_merging.json", json.dumps([hierarchy]) + "\n")
    meta = {"model_cat": spec.category, "anno_id": spec.anno_id, "model_id": entry.id}
    _write_text(directory / "meta.json", json.dumps(meta) + "\n")
    model_licence = model_licence_text(archive, entry)
    provenance = {
        "anno_id": spec.anno_id,
        "category": spec.category,
        "split": spec.split,
        "library": entry.library,
        "licence": LIBRARY_LICENCES[entry.library],
        "attribution": attribution(entry),
        "catalog": {
            **{k: v for k, v in asdict(entry).items() if k not in ("size_cm", "rotation")},
            "size_cm": list(entry.size_cm),
            "rotation": [list(row) for row in entry.rotation],
        },
        "archive_sha256": archive_digest,
        "obj_sha256": parts.obj_digest,
        "anisotropy": round(parts.anisotropy, 6),
        "parts": len(parts.part_shares),
        "components": parts.components,
        "debris": parts.debris,
        "debris_share": round(parts.debris_share, 6),
        "faces": int(len(parts.faces)),
        "builder": BUILD_PARAMS,
    }
    _write_text(directory / "provenance.json", _json(provenance))
    library_licence = read_member(archive, "LICENSE.TXT").decode("utf-8", errors="replace")
    _write_text(
        directory / "licence.txt",
        f"{attribution(entry)}\n\n{model_licence}\n{'-' * 72}\n{library_licence}",
    )
    return provenance


def write_dataset(
    root: str | os.PathLike,
    archive_dir: str | os.PathLike = ARCHIVE_DIR,
    categories: Sequence[str] = CATEGORIES,
    seed: int = 0,
    splits: Sequence[str] = ("train", "val", "test"),
    progress: bool = False,
) -> list[dict]:
    """Build every planned model (:func:`plan`) under ``root`` in PartNet's layout.

    Same archives and arguments give byte-identical files. Returns the provenance
    record of every shape written; ``root/provenance.json`` holds them all with the
    archives' digests, ``root/ATTRIBUTION.md`` the credit lines.
    """
    root = Path(root)
    specs = [s for s in plan(archive_dir, categories, seed) if s.split in splits]
    digests = {lib: file_digest(archive_path(lib, archive_dir)) for lib in LIBRARIES}
    iterator: Iterable[FurnitureSpec] = specs
    if progress:
        from tqdm import tqdm

        iterator = tqdm(specs, desc="furniture", unit="model")
    records = [
        write_shape(
            spec, root, archive_path(spec.entry.library, archive_dir), digests[spec.entry.library]
        )
        for spec in iterator
    ]
    stats = root / "stats" / "train_val_test_split"
    stats.mkdir(parents=True, exist_ok=True)
    for category in categories:
        for split in ("train", "val", "test"):
            listed = [
                {"anno_id": s.anno_id, "model_id": s.entry.id}
                for s in specs
                if s.category == category and s.split == split
            ]
            _write_text(stats / f"{category}.{split}.json", json.dumps(listed, indent=1) + "\n")
    _write_text(
        root / "provenance.json",
        _json({"archives": digests, "builder": BUILD_PARAMS, "shapes": records}),
    )
    lines = [
        "# Attribution",
        "",
        "Models of Debian's sweethome3d-furniture, used under their licences:",
        "",
    ]
    lines += [f"- `{r['anno_id']}`: {r['attribution']}" for r in records]
    _write_text(root / "ATTRIBUTION.md", "\n".join(lines) + "\n")
    return records
