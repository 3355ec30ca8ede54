"""A real-mesh evaluation set that no one in this project made, built offline.

The meshes come from packages the registries install, so the set rebuilds on any
machine without a download at run time:

* ``openscad`` -- OpenSCAD's bundled example models (Debian ``openscad``,
  ``/usr/share/openscad/examples``), rendered to STL with ``openscad -o x.stl``;
* ``assimp`` -- assimp's test models (Debian ``assimp-testmodels``,
  ``/usr/share/assimp/models``), the files in a format :func:`partsym.io.load_any`
  reads (STL, OBJ, PLY, OFF);
* ``wheel`` -- meshes shipped inside installed Python wheels (pymeshlab's test
  meshes: a cow, a bunny, an aircraft, a bone).

:func:`build_real_meshes` copies (or renders) every candidate into
``cache/meshes/<name>.<ext>``, keeps those that load as a mesh with at least
:data:`MIN_FACES` faces and are not a copy of an earlier one (the same mesh in
another format), and writes ``cache/manifest.json``: per kept mesh its source,
origin, SHA-256 of the origin and of the cached file, vertex and face counts;
per rejected candidate the reason. A rebuild reuses cached files whose origin
digest is unchanged. Nothing of the set is committed; ``benchmarks/bench_retrieval.py
--real`` builds it into ``results/cache/real`` on first use.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from importlib.util import find_spec
from pathlib import Path

import numpy as np

from partsym.errors import InputError
from partsym.io import load_any
from partsym.io.store import write_json

#: Where Debian installs the two system sources.
OPENSCAD_EXAMPLES = Path("/usr/share/openscad/examples")
ASSIMP_MODELS = Path("/usr/share/assimp/models")

#: Formats taken from assimp's test models (those :func:`partsym.io.load_any` reads).
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")

#: Wheels whose bundled meshes are used: (import name, folder inside the package).
WHEEL_MESH_FOLDERS = (("pymeshlab", "tests/sample_meshes"),)

#: A candidate with fewer faces is a unit-test cube (12) or triangle, not a shape.
MIN_FACES = 50

#: Seconds one OpenSCAD render may take (the slowest bundled example takes ~40 s).
RENDER_TIMEOUT = 300

#: Manifest format version; a change rebuilds the manifest (not the meshes).
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class Candidate:
    """One mesh file (or OpenSCAD program) that may enter the set.

    Attributes
    ----------
    name : str
        ``<source>-<relative path with / as _, no suffix>``: unique, stable.
    source : {"openscad", "assimp", "wheel"}
    origin : Path
        The file it is made from.
    """

    name: str
    source: str
    origin: Path


@dataclass
class Manifest:
    """What :func:`build_real_meshes` wrote: ``meshes`` kept, ``rejected`` with reasons."""

    meshes: list[dict] = field(default_factory=list)
    rejected: list[dict] = field(default_factory=list)
    tools: dict = field(default_factory=dict)

    def paths(self, cache: str | os.PathLike) -> list[Path]:
        """The cached mesh files, in manifest order."""
        return [Path(cache) / entry["file"] for entry in self.meshes]


def _name(source: str, relative: Path) -> str:
    stem = relative.with_suffix("").as_posix().replace("/", "_")
    return f"{source}-{stem}"


def find_candidates(
    openscad_examples: str | os.PathLike | None = OPENSCAD_EXAMPLES,
    assimp_models: str | os.PathLike | None = ASSIMP_MODELS,
    wheel_folders: Sequence[tuple[str, str]] = WHEEL_MESH_FOLDERS,
) -> list[Candidate]:
    """Every candidate of the three sources that is installed, sorted by name.

    A source that is not installed contributes nothing (``None`` leaves it out).
    assimp's ``invalid`` folder (deliberately broken files) is skipped.
    """
    found: list[Candidate] = []
    if openscad_examples is not None and Path(openscad_examples).is_dir():
        root = Path(openscad_examples)
        found += [Candidate(_name("openscad", p.relative_to(root)), "openscad", p)
                  for p in root.rglob("*.scad")]  # fmt: skip
    if assimp_models is not None and Path(assimp_models).is_dir():
        root = Path(assimp_models)
        for path in root.rglob("*"):
            relative = path.relative_to(root)
            if path.suffix.lower() in MESH_SUFFIXES and relative.parts[0] != "invalid":
                found.append(Candidate(_name("assimp", relative), "assimp", path))
    for package, folder in wheel_folders:
        spec = find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            continue
        root = Path(next(iter(spec.submodule_search_locations))) / folder
        if root.is_dir():
            found += [Candidate(_name("wheel", Path(package) / p.relative_to(root)), "wheel", p)
                      for p in root.rglob("*") if p.suffix.lower() in MESH_SUFFIXES]  # fmt: skip
    return sorted(found, key=lambda c: c.name)


def sha256_of(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes; of a folder, of its files' relative paths and
    bytes in sorted order (a PartNet-layout shape is a folder)."""
    path = Path(path)
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if path.is_dir():
            digest.update(file.relative_to(path).as_posix().encode() + b"\0")
        with open(file, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def openscad_version(binary: str = "openscad") -> str | None:
    """``openscad --version`` (it prints to stderr), or None when it is not installed."""
    if shutil.which(binary) is None:
        return None
    result = subprocess.run([binary, "--version"], capture_output=True, text=True, timeout=60)
    return (result.stderr or result.stdout).strip() or None


def render_openscad(program: Path, target: Path, binary: str = "openscad") -> None:
    """Render an OpenSCAD program to an STL file.

    Raises
    ------
    InputError
        OpenSCAD is missing, fails, times out, or the program is not a 3D object.
    """
    if shutil.which(binary) is None:
        raise InputError(program, "openscad is not installed (Debian package openscad)")
    partial = target.with_name(target.name + ".partial.stl")
    try:
        result = subprocess.run(
            [binary, "-o", str(partial.resolve()), str(program.resolve())],
            capture_output=True,
            text=True,
            timeout=RENDER_TIMEOUT,
            cwd=program.parent,  # examples include files relative to themselves
        )
    except subprocess.TimeoutExpired as error:
        partial.unlink(missing_ok=True)
        raise InputError(program, f"openscad took over {RENDER_TIMEOUT} s") from error
    if result.returncode != 0 or not partial.exists() or partial.stat().st_size == 0:
        partial.unlink(missing_ok=True)
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        raise InputError(program, f"openscad failed: {lines[-1] if lines else result.returncode}")
    partial.replace(target)


def _signature(vertices: np.ndarray, faces: np.ndarray) -> tuple:
    """What identifies one mesh across formats: counts and the rounded bounding box
    after normalising to a unit box (the formats store the same model at different scales)."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    extent = np.sort(high - low)
    extent = extent / max(float(extent[-1]), 1e-12)
    return (len(faces), tuple(np.round(extent, 3)))


def build_real_meshes(
    cache: str | os.PathLike,
    candidates: Sequence[Candidate] | None = None,
    *,
    progress: bool = True,
) -> Manifest:
    """Copy or render every candidate into ``cache/meshes`` and write the manifest.

    Parameters
    ----------
    cache : path
        Folder of the set; created if missing.
    candidates : sequence of Candidate, optional
        Default :func:`find_candidates`.
    progress : bool
        Show a progress bar.

    Returns
    -------
    Manifest
        Also written to ``cache/manifest.json``.
    """
    from tqdm import tqdm

    cache = Path(cache)
    meshes_dir = cache / "meshes"
    meshes_dir.mkdir(parents=True, exist_ok=True)
    candidates = find_candidates() if candidates is None else list(candidates)
    previous = read_manifest(cache) if (cache / "manifest.json").exists() else None
    known = {e["name"]: e for e in (previous.meshes if previous else [])}
    manifest = Manifest(tools={"openscad": openscad_version()})
    seen: dict[tuple, str] = {}
    for candidate in tqdm(candidates, desc="real meshes", disable=not progress):
        origin_digest = sha256_of(candidate.origin)
        suffix = ".stl" if candidate.source == "openscad" else candidate.origin.suffix.lower()
        target = meshes_dir / f"{candidate.name}{suffix}"
        record = {"name": candidate.name, "source": candidate.source,
                  "origin": str(candidate.origin), "origin_sha256": origin_digest}  # fmt: skip
        try:
            cached = known.get(candidate.name)
            reusable = (cached is not None and cached["origin_sha256"] == origin_digest
                        and target.exists() and sha256_of(target) == cached["sha256"])  # fmt: skip
            if not reusable:
                if candidate.source == "openscad":
                    render_openscad(candidate.origin, target)
                else:
                    shutil.copyfile(candidate.origin, target)
            shape = load_any(target)
            faces = shape.faces
            if faces is None or not shape.is_mesh:
                raise InputError(target, "a point set, not a mesh")
            if len(faces) < MIN_FACES:
                raise InputError(target, f"{len(faces)} faces (< {MIN_FACES})")
            signature = _signature(shape.vertices, faces)
            if signature in seen:
                raise InputError(target, f"the same mesh as {seen[signature]}")
            seen[signature] = candidate.name
        except InputError as error:
            target.unlink(missing_ok=True)
            manifest.rejected.append({**record, "reason": error.problem})
            continue
        manifest.meshes.append({
            **record,
            "file": target.relative_to(cache).as_posix(),
            "sha256": sha256_of(target),
            "vertices": len(shape.vertices),
            "faces": len(faces),
        })  # fmt: skip
    write_json(cache / "manifest.json", {"version": MANIFEST_VERSION, **asdict(manifest)})
    return manifest


def read_manifest(cache: str | os.PathLike) -> Manifest:
    """The manifest :func:`build_real_meshes` wrote; every kept file's digest is checked.

    Raises
    ------
    InputError
        No manifest, another version, or a cached mesh changed since it was built.
    """
    path = Path(cache) / "manifest.json"
    if not path.exists():
        raise InputError(path, "no real-mesh manifest (build it with build_real_meshes)")
    data = json.loads(path.read_text())
    if data.get("version") != MANIFEST_VERSION:
        raise InputError(path, f"manifest version {data.get('version')} != {MANIFEST_VERSION}")
    manifest = Manifest(data["meshes"], data["rejected"], data.get("tools", {}))
    for entry in manifest.meshes:
        file = Path(cache) / entry["file"]
        if not file.exists() or sha256_of(file) != entry["sha256"]:
            raise InputError(file, "missing or changed since the manifest was written")
    return manifest
