"""The files of ``partsym detect``: :func:`write_detection`.

Writes one :class:`~partsym.detect.detector.Detection` into a folder:
``symmetries.json`` (:func:`partsym.detect.records.detection_record`), ``cloud.ply``
(the normalised cloud with normals and part labels), one ``symmetry_K.ply`` per
symmetry (the cloud coloured by region, with an ``int label``: region index, -1
outside) and ``preview.png`` (one panel per symmetry, :mod:`partsym.report.preview`).
``symmetry_K.ply`` files left by an earlier run are removed, so the folder always
describes one detection.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from partsym.detect.detector import Detection
from partsym.detect.records import detection_record


def write_detection(
    detection: Detection, out: str | os.PathLike, *, preview: bool = True
) -> list[Path]:
    """Write ``symmetries.json``, ``cloud.ply``, ``symmetry_K.ply`` and ``preview.png``.

    Files ``symmetry_K.ply`` left from an earlier run in ``out`` are removed, so
    the folder always describes one detection.

    Returns
    -------
    list of Path
        The files written.
    """
    from partsym.io.ply import write_points_ply
    from partsym.io.store import write_json
    from partsym.report.preview import region_colours, write_preview

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob("symmetry_*.ply"):
        stale.unlink()
    cloud = detection.cloud
    written = [out / "cloud.ply"]
    write_points_ply(written[0], cloud.points, normals=cloud.normals, labels=cloud.part)
    panels, titles = [], []
    for index, symmetry in enumerate(detection.symmetries):
        grown = symmetry.growth.regions if symmetry.growth is not None else None
        colours, labels = region_colours(len(cloud), symmetry.regions, grown)
        path = out / f"symmetry_{index}.ply"
        write_points_ply(path, cloud.points, normals=cloud.normals, colors=colours, labels=labels)
        written.append(path)
        panels.append((symmetry.regions, grown))
        titles.append(
            f"symmetry {index}: {len(symmetry.regions)} regions, "
            f"d_ICP {np.nanmax(symmetry.pairwise):.4f}"
        )
    json_path = out / "symmetries.json"
    write_json(json_path, detection_record(detection))
    written.insert(0, json_path)
    if preview:
        write_preview(out / "preview.png", cloud.points, panels, titles=titles)
        written.append(out / "preview.png")
    return written
