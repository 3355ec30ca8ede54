"""Workflow jobs of the ``patches`` and ``views`` stages, one shape each.

:func:`patch_job` reads a cloud and writes its multi-size geodesic patches
(:func:`partsym.geometry.patches.compute_patches`) as a Zarr patch store;
:func:`view_job` writes the SymCL view pairs of a training shape
(:func:`partsym.train.views.training_views`, ``(V, 2, 512, 3)``) as a Zarr view
store. Both return ``False`` and leave a failure record when the shape fails.
"""

from __future__ import annotations

import logging
import os

from partsym.workflow.runner import run_job

log = logging.getLogger(__name__)


def patch_job(
    cloud_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    method: str,
    sizes: list[int],
    n_fps: int,
    n_jobs: int = 1,
    key: str = "",
) -> bool:
    """Inference patches of one shape (the ``patches`` stage); ``False`` if it failed."""
    import time

    from partsym.geometry.patches import compute_patches
    from partsym.io.artefacts import load_cloud, write_patch_store

    def work() -> None:
        cloud = load_cloud(cloud_path)
        started = time.perf_counter()
        patches = compute_patches(
            cloud.points, cloud.centres, sizes, method=method, n_fps=n_fps, n_jobs=n_jobs
        )
        write_patch_store(output, patches, attrs={"cloud": str(cloud_path), "key": key})
        log.info(
            "%s: %d centres x %d sizes (%s) in %.1f s",
            cloud_path,
            len(cloud.centres),
            len(patches.sizes),
            method,
            time.perf_counter() - started,
        )

    return run_job(output, str(cloud_path), work)


def view_job(
    cloud_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    method: str,
    sizes: list[int],
    counts: list[int],
    n_fps: int,
    seed: int,
    offset: bool,
    anisotropic: bool,
    reflection: bool,
    n_jobs: int = 1,
    key: str = "",
) -> bool:
    """SymCL training view pairs of one shape (the ``views`` stage); ``False`` if it failed."""
    from partsym.io.artefacts import load_cloud, write_view_store
    from partsym.train.views import training_views

    def work() -> None:
        cloud = load_cloud(cloud_path)
        # A shape with fewer FPS centres than asked gets as many views as it has centres.
        capped = [min(c, len(cloud.centres)) for c in counts]
        views = training_views(
            cloud.points,
            cloud.centres,
            sizes,
            capped,
            seed=seed,
            offset=offset,
            anisotropic=anisotropic,
            reflect=reflection,
            method=method,
            n_fps=n_fps,
            n_jobs=n_jobs,
        )
        write_view_store(output, views, attrs={"cloud": str(cloud_path), "key": key})
        log.info("%s: %d view pairs", cloud_path, len(views.size))

    return run_job(output, str(cloud_path), work)
