"""Workflow jobs of the annotate stages: ``parts``, ``delta_sym`` and ``gt``.

:func:`parts_job` samples every leaf part of one shape and computes the part d_ICP
matrix (a part store, ``<sid>.npz``); :func:`delta_sym_job` chooses δ_sym of one
category from its calibration shapes' part stores (``delta/<category>.json``; it
raises instead of recording a failure, since every ground truth of the category
depends on it); :func:`gt_job` writes one shape's ground-truth groups at that
threshold (``<sid>.json``). See ``docs/annotate.md``.
"""

from __future__ import annotations

import logging
import os

from partsym.errors import InputError
from partsym.io.store import ShapeFailed
from partsym.workflow.runner import run_job

log = logging.getLogger(__name__)


# ------------------------------------------------------------------- annotate
def parts_job(
    shape_dir: str | os.PathLike,
    output: str | os.PathLike,
    *,
    points_per_part: int,
    max_parts: int,
    seed: int,
    icp: dict,
    n_jobs: int = 1,
) -> bool:
    """Part clouds and part d_ICP matrix of one shape (first step of ``annotate``)."""
    from partsym.annotate.parts import annotate_parts
    from partsym.io.artefacts import save_part_set

    def work() -> None:
        parts = annotate_parts(
            shape_dir,
            points_per_part=points_per_part,
            max_parts=max_parts,
            seed=seed,
            icp=icp,
            n_jobs=n_jobs,
        )
        save_part_set(parts, output)
        log.info(
            "%s: %d parts%s",
            shape_dir,
            len(parts.part_ids),
            f" ({parts.skipped})" if parts.skipped else "",
        )

    return run_job(output, str(shape_dir), work)


def delta_sym_job(
    category: str,
    part_stores: list[str | os.PathLike],
    output: str | os.PathLike,
    *,
    given: float | None,
    grid: dict,
) -> dict:
    """δ_sym of one category from its calibration shapes' part stores (``delta_{cat}.json``).

    Failed shapes are left out with a log line. Unlike per-shape jobs this one
    raises when no threshold can be chosen: every ground truth of the category
    depends on it.
    """
    from partsym.annotate.groups import choose_delta_sym
    from partsym.io.artefacts import load_part_set, write_record

    part_sets = []
    if given is None:
        for path in part_stores:
            try:
                part_sets.append(load_part_set(path))
            except (ShapeFailed, InputError) as error:
                log.warning("calibration of %s leaves out %s: %s", category, path, error)
    choice = choose_delta_sym(category, part_sets, given=given, grid=grid)
    write_record(output, choice)
    log.info(
        "%s: delta_sym %.5f (%s on %d shapes)",
        category,
        choice["delta_sym"],
        choice["source"],
        choice["shapes"],
    )
    return choice


def gt_job(
    part_store: str | os.PathLike,
    delta_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    sid: str,
    category: str,
) -> bool:
    """Ground-truth groups of one shape at its category's δ_sym (``gt/{sid}.json``)."""
    from partsym.annotate.groups import ground_truth
    from partsym.io.artefacts import load_part_set, read_record, write_record

    def work() -> None:
        delta = read_record(delta_path, "delta_sym choice")["delta_sym"]
        record = ground_truth(load_part_set(part_store), delta, sid=sid, category=category)
        write_record(output, record)

    return run_job(output, str(part_store), work)
