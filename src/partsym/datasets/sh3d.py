"""Sweet Home 3D furniture libraries: catalogs, licences and model meshes.

Debian's ``sweethome3d-furniture`` ships furniture libraries as zip archives
(``*.sh3f``) under :data:`ARCHIVE_DIR`. Each holds a catalog,
``PluginFurnitureCatalog.properties`` (a Java properties file: ``name#N``,
``category#N``, ``model#N``, ``creator#N``, ``width#N``, ``modelRotation#N``, ...),
a ``LICENSE.TXT`` and one folder per model with its OBJ, MTL and textures.

This module reads those archives and nothing else: :func:`read_catalog` lists the
entries of one archive, :func:`load_model` returns an entry's mesh placed as Sweet
Home 3D places it (the catalog's ``modelRotation`` applied, Y up, centred, in
metres at the catalog's size). The furniture dataset built from it is
:mod:`partsym.datasets.furniture`.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from partsym.errors import InputError

__all__ = [
    "ARCHIVE_DIR",
    "CATALOG_FILE",
    "LIBRARY_LICENCES",
    "CatalogEntry",
    "PlacedModel",
    "archive_path",
    "file_digest",
    "load_model",
    "read_catalog",
    "read_properties",
]

#: Where Debian's ``sweethome3d-furniture`` installs the archives.
ARCHIVE_DIR = Path("/usr/share/sweethome3d/furniture")

#: The catalog inside every archive (English; translations sit beside it).
CATALOG_FILE = "PluginFurnitureCatalog.properties"

#: Licence of each library as Debian's copyright file states it.
LIBRARY_LICENCES = {
    "BlendSwap-CC-0": "CC0-1.0",
    "BlendSwap-CC-BY": "CC-BY-3.0",
    "Scopia": "CC-BY-3.0",
    "KatorLegaz": "CC-BY-3.0-US",
    "Reallusion": "CC-BY-3.0-US",
}

_UNICODE_ESCAPE = re.compile(r"\\u([0-9a-fA-F]{4})")


@dataclass(frozen=True)
class CatalogEntry:
    """One piece of furniture of a library's catalog.

    Attributes
    ----------
    library : str
        The archive's stem (``BlendSwap-CC-0``).
    index : int
        ``N`` of the catalog's ``key#N`` lines.
    id : str
        The catalog's ``id#N`` (``Scopia#bed1``).
    name, category, creator : str
        English name, catalog category (``Living room``), the model's author.
    model : str
        Path of the OBJ inside the archive, without the leading ``/``.
    size_cm : (3,) tuple of float
        Catalog width, height, depth in centimetres: the extent Sweet Home 3D gives
        the model along x, y, z after ``rotation``.
    rotation : (3, 3) tuple of tuples
        The catalog's ``modelRotation`` (row-major; the identity when absent).
    tags : str
    """

    library: str
    index: int
    id: str
    name: str
    category: str
    creator: str
    model: str
    size_cm: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...]
    tags: str = ""

    @property
    def model_folder(self) -> str:
        """The archive folder holding the model's files (``blendswap-cc-0/oakChair``)."""
        return self.model.rsplit("/", 1)[0]


@dataclass(frozen=True)
class PlacedModel:
    """An entry's mesh as Sweet Home 3D shows it.

    Attributes
    ----------
    vertices : (n, 3) float64
        Metres, Y up, the bounding box centred on the origin.
    faces : (m, 3) int64
    scale : (3,) float64
        Catalog extent over the mesh's extent per axis (metres per OBJ unit); the
        uniform scale applied is their geometric mean.
    anisotropy : float
        ``max(scale) / min(scale) - 1``: how far the catalog's aspect departs from
        the mesh's (0 for a catalog size that fits the mesh).
    obj_digest : str
        SHA-256 of the OBJ bytes in the archive.
    """

    vertices: np.ndarray
    faces: np.ndarray
    scale: np.ndarray
    anisotropy: float
    obj_digest: str


def archive_path(library: str, directory: str | os.PathLike = ARCHIVE_DIR) -> Path:
    """``directory/<library>.sh3f``, or an :class:`InputError` naming the package."""
    path = Path(directory) / f"{library}.sh3f"
    if not path.is_file():
        raise InputError(
            path,
            "furniture library not found (Debian package sweethome3d-furniture: "
            "bash scripts/system-deps.sh --furniture)",
        )
    return path


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_properties(text: str) -> dict[str, str]:
    """Parse a Java properties file (``key=value`` lines, ``#`` comments, ``\\uXXXX``).

    Continuation lines (a trailing backslash) are joined; the catalogs use ``=`` only.
    """
    out: dict[str, str] = {}
    pending = ""
    for raw in text.splitlines():
        line = pending + raw.strip()
        pending = ""
        if line.endswith("\\") and not line.endswith("\\\\"):
            pending = line[:-1]
            continue
        if not line or line[0] in "#!" or "=" not in line:
            continue
        key, value = line.split("=", 1)
        value = _UNICODE_ESCAPE.sub(lambda m: chr(int(m.group(1), 16)), value.strip())
        out[key.strip()] = value.replace("\\:", ":").replace("\\=", "=").replace("\\\\", "\\")
    return out


def _rotation(text: str | None, source: Path, index: int) -> tuple[tuple[float, ...], ...]:
    if not text:
        return ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    values = [float(v) for v in text.split()]
    if len(values) != 9:
        raise InputError(source, f"modelRotation#{index} needs 9 numbers, has {len(values)}")
    return tuple(tuple(values[3 * r : 3 * r + 3]) for r in range(3))


def read_catalog(archive: str | os.PathLike) -> list[CatalogEntry]:
    """The entries of one library archive, in catalog order.

    Raises
    ------
    InputError
        When the archive is not a zip or has no catalog, or an entry lacks its
        name, category, model or size.
    """
    archive = Path(archive)
    library = archive.stem
    try:
        with zipfile.ZipFile(archive) as bundle:
            text = bundle.read(CATALOG_FILE).decode("latin-1")
    except (zipfile.BadZipFile, OSError) as error:
        raise InputError(archive, f"not a readable furniture archive ({error})") from None
    except KeyError:
        raise InputError(archive, f"no {CATALOG_FILE} in the archive") from None
    props = read_properties(text)
    indices = sorted({int(k.split("#", 1)[1]) for k in props if re.fullmatch(r"id#\d+", k)})
    entries = []
    for index in indices:
        try:
            size = tuple(float(props[f"{axis}#{index}"]) for axis in ("width", "height", "depth"))
            entries.append(
                CatalogEntry(
                    library=library,
                    index=index,
                    id=props[f"id#{index}"],
                    name=props[f"name#{index}"],
                    category=props[f"category#{index}"],
                    creator=props.get(f"creator#{index}", ""),
                    model=props[f"model#{index}"].lstrip("/"),
                    size_cm=(size[0], size[1], size[2]),
                    rotation=_rotation(props.get(f"modelRotation#{index}"), archive, index),
                    tags=props.get(f"tags#{index}", ""),
                )
            )
        except KeyError as missing:
            raise InputError(archive, f"catalog entry {index} lacks {missing.args[0]}") from None
        except ValueError as error:
            raise InputError(archive, f"catalog entry {index}: {error}") from None
    return entries


def read_member(archive: str | os.PathLike, member: str) -> bytes:
    """The bytes of one file of an archive (an :class:`InputError` when absent)."""
    try:
        with zipfile.ZipFile(archive) as bundle:
            return bundle.read(member)
    except KeyError:
        raise InputError(archive, f"no {member} in the archive") from None
    except (zipfile.BadZipFile, OSError) as error:
        raise InputError(archive, f"not a readable furniture archive ({error})") from None


def model_licence_text(archive: str | os.PathLike, entry: CatalogEntry) -> str:
    """The per-model licence note of the archive (BlendSwap's ``*LICENSE*.txt``), or ``""``."""
    prefix = entry.model_folder + "/"
    with zipfile.ZipFile(archive) as bundle:
        for name in sorted(bundle.namelist()):
            if (
                name.startswith(prefix)
                and "licen" in name.lower()
                and name.lower().endswith(".txt")
            ):
                return bundle.read(name).decode("utf-8", errors="replace")
    return ""


def load_model(archive: str | os.PathLike, entry: CatalogEntry) -> PlacedModel:
    """An entry's triangles, placed as Sweet Home 3D places them.

    The OBJ is read without its materials (only geometry matters here), the
    catalog rotation is applied, the bounding box is centred on the origin, and the
    mesh is scaled uniformly to the catalog's size in metres (the geometric mean of
    the per-axis ratios, so copies stay copies; Sweet Home 3D would stretch each
    axis to fit, which :attr:`PlacedModel.anisotropy` measures). Sweet Home 3D,
    like PartNet, has Y up.

    Raises
    ------
    InputError
        When the OBJ is missing, unreadable or has no triangles.
    """
    data = read_member(archive, entry.model)
    source = f"{archive}:{entry.model}"
    try:
        loaded = trimesh.load(
            io.BytesIO(data), file_type="obj", process=False, force="mesh", skip_materials=True
        )
    except Exception as error:  # trimesh raises many types for a broken file
        raise InputError(source, f"cannot be parsed as OBJ ({type(error).__name__})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(source, "contains no triangles")
    vertices = np.asarray(loaded.vertices, dtype=np.float64) @ np.asarray(entry.rotation).T
    faces = np.asarray(loaded.faces, dtype=np.int64)
    used = np.unique(faces)
    low, high = vertices[used].min(axis=0), vertices[used].max(axis=0)
    extent = high - low
    if not np.all(np.isfinite(extent)) or extent.max() <= 0:
        raise InputError(source, "has no extent")
    target = np.asarray(entry.size_cm, dtype=np.float64) / 100.0
    # A flat model (a zero extent) takes its scale from the other axes.
    valid = extent > 1e-9 * extent.max()
    scale = np.where(valid, target / np.where(valid, extent, 1.0), np.nan)
    uniform = float(np.exp(np.nanmean(np.log(scale))))
    anisotropy = float(np.nanmax(scale) / np.nanmin(scale) - 1.0)
    placed = (vertices - (low + high) / 2.0) * uniform
    return PlacedModel(
        vertices=placed,
        faces=faces,
        scale=scale,
        anisotropy=anisotropy,
        obj_digest=hashlib.sha256(data).hexdigest(),
    )
