"""Old module paths of partsym 0.1 (flat modules), kept importable.

partsym's modules moved into packages per stage family (docs/architecture.md).
``import partsym`` installs a finder that serves each old path, e.g.
``partsym.patches``, as a module whose names resolve, on first use, to where
they live now (``partsym.geometry.patches.compute_patches``,
``partsym.io.artefacts.read_patch_store``). Importing an old path warns with a
:class:`DeprecationWarning` naming the new one; new code imports the new paths.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

__all__ = ["MOVED", "install"]

#: Old module -> {public name: the module that defines it now}.
MOVED: dict[str, dict[str, str]] = {
    "partsym._icp_kernels": {
        "LEAF_SIZE": "partsym.icp.kernels",
        "STACK_DEPTH": "partsym.icp.kernels",
        "build_cell_table": "partsym.icp.kernels",
        "build_kdtree": "partsym.icp.kernels",
        "chamfer": "partsym.icp.kernels",
        "literal_pair": "partsym.icp.kernels",
        "nearest_many": "partsym.icp.kernels",
        "run_icp": "partsym.icp.kernels",
        "run_icp_accelerated": "partsym.icp.kernels",
        "search_pair": "partsym.icp.kernels",
        "tree_nearest": "partsym.icp.kernels",
    },
    "partsym.batches": {
        "BATCH_PATTERN": "partsym.workflow.batches",
        "BatchTask": "partsym.workflow.batches",
        "batch_name": "partsym.workflow.batches",
        "journal_path": "partsym.workflow.batches",
        "plan_batches": "partsym.workflow.batches",
        "read_manifest": "partsym.workflow.batches",
        "run_batch": "partsym.workflow.batches",
    },
    "partsym.cloud": {
        "CLOUD_FORMAT": "partsym.io.artefacts",
        "Cloud": "partsym.geometry.cloud",
        "load_cloud": "partsym.io.artefacts",
        "sample_shape": "partsym.geometry.cloud",
        "save_cloud": "partsym.io.artefacts",
        "save_cloud_failure": "partsym.io.artefacts",
    },
    "partsym.cluster": {
        "cluster_distances": "partsym.detect.cluster",
        "cluster_embeddings": "partsym.detect.cluster",
        "cosine_distance_matrix": "partsym.detect.cluster",
    },
    # the descriptor moved below partsym.nn, whose descriptor-mlp encoder learns on it
    "partsym.detect.descriptors": {
        "BLOCK_WEIGHTS": "partsym.geometry.descriptors",
        "DESCRIPTOR_DIM": "partsym.geometry.descriptors",
        "describe": "partsym.geometry.descriptors",
    },
    "partsym.descriptors": {
        "BLOCK_WEIGHTS": "partsym.geometry.descriptors",
        "DESCRIPTOR_DIM": "partsym.geometry.descriptors",
        "describe": "partsym.geometry.descriptors",
    },
    "partsym.detect_jobs": {
        "DETECT_MODELS": "partsym.workflow.detect_jobs",
        "DETECT_STAGES": "partsym.workflow.detect_jobs",
        "checked_key": "partsym.workflow.detect_jobs",
        "cluster_job": "partsym.workflow.detect_jobs",
        "detect_stage_keys": "partsym.workflow.detect_jobs",
        "embed_job": "partsym.workflow.detect_jobs",
        "grow_job": "partsym.workflow.detect_jobs",
        "oracle_cluster_job": "partsym.workflow.detect_jobs",
        "read_clusters": "partsym.io.artefacts",
        "read_embedding": "partsym.io.artefacts",
        "read_symmetries": "partsym.io.artefacts",
        "verify_job": "partsym.workflow.detect_jobs",
    },
    "partsym.embedding": {
        "DESCRIPTOR": "partsym.detect.embedding",
        "Embedder": "partsym.detect.embedding",
        "embed_patches": "partsym.detect.embedding",
        "gather_patches": "partsym.detect.embedding",
        "patch_rows": "partsym.detect.embedding",
        "resolve_embedder": "partsym.detect.embedding",
        "save_embedding": "partsym.io.artefacts",
    },
    "partsym.geodesic": {
        "GeodesicSolver": "partsym.geometry.geodesic",
        "Nearest": "partsym.geometry.geodesic",
        "NearestTask": "partsym.geometry.geodesic",
        "knn_graph": "partsym.geometry.geodesic",
        "smallest_k": "partsym.geometry.geodesic",
    },
    "partsym.grow": {
        "Growth": "partsym.detect.grow",
        "GrowthField": "partsym.detect.grow",
        "grow_regions": "partsym.detect.grow",
        "growth_field": "partsym.detect.grow",
    },
    "partsym.patches": {
        "PAPER_SIZES": "partsym.geometry.patches",
        "PAPER_VIEW_COUNTS": "partsym.train.views",
        "PATCH_POINTS": "partsym.geometry.patches",
        "PatchSet": "partsym.geometry.patches",
        "ViewSet": "partsym.train.views",
        "compute_patches": "partsym.geometry.patches",
        "euclidean_nearest": "partsym.geometry.patches",
        "patch_fps": "partsym.geometry.patches",
        "read_patch_store": "partsym.io.artefacts",
        "read_view_store": "partsym.io.artefacts",
        "training_views": "partsym.train.views",
        "write_patch_store": "partsym.io.artefacts",
        "write_view_store": "partsym.io.artefacts",
    },
    "partsym.pipeline": {
        "annotate_status_table": "partsym.workflow.status",
        "build_dataset": "partsym.workflow.data_jobs",
        "delta_sym_job": "partsym.workflow.annotate_jobs",
        "gt_job": "partsym.workflow.annotate_jobs",
        "icp_matrix_job": "partsym.workflow.icp_jobs",
        "icp_status_table": "partsym.workflow.status",
        "log_to_file": "partsym.workflow.logs",
        "parts_job": "partsym.workflow.annotate_jobs",
        "patch_job": "partsym.workflow.patch_jobs",
        "patch_status_table": "partsym.workflow.status",
        "read_icp_store": "partsym.io.artefacts",
        "sample_job": "partsym.workflow.data_jobs",
        "sample_status_table": "partsym.workflow.status",
        "view_job": "partsym.workflow.patch_jobs",
    },
    "partsym.provenance": {
        "derive_seed": "partsym.workflow.keys",
        "stage_key": "partsym.workflow.keys",
    },
    "partsym.regions": {
        "CentreNeighbourhood": "partsym.detect.regions",
        "Hypothesis": "partsym.detect.regions",
        "Refiner": "partsym.detect.regions",
        "centre_neighbourhood": "partsym.detect.regions",
        "hypotheses_from_labels": "partsym.detect.regions",
        "merge_duplicates": "partsym.detect.regions",
        "point_spacing": "partsym.detect.regions",
    },
    "partsym.sampling": {
        "farthest_point_sampling": "partsym.geometry.sampling",
        "farthest_point_sampling_reference": "partsym.geometry.sampling",
        "normalize": "partsym.geometry.sampling",
    },
    "partsym.verify": {
        "REASONS": "partsym.detect.verify",
        "Verification": "partsym.detect.verify",
        "split_regions": "partsym.detect.verify",
        "verify_regions": "partsym.detect.verify",
    },
    "partsym.viz": {
        "GREY": "partsym.report.preview",
        "region_colours": "partsym.report.preview",
        "write_preview": "partsym.report.preview",
    },
}


class _MovedModule(types.ModuleType):
    """An old module path whose attributes resolve to their new modules."""

    def __getattr__(self, name: str):
        new = MOVED[self.__name__].get(name)
        if new is None:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(new), name)
        setattr(self, name, value)
        return value

    def __dir__(self) -> list[str]:
        return sorted(MOVED[self.__name__])


class _MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        return _MovedModule(spec.name)

    def exec_module(self, module) -> None:
        targets = sorted(set(MOVED[module.__name__].values()))
        module.__all__ = sorted(MOVED[module.__name__])
        warnings.warn(
            f"{module.__name__} moved; import from {', '.join(targets)}",
            DeprecationWarning,
            stacklevel=3,
        )


def install() -> None:
    """Serve the old module paths (idempotent; ``import partsym`` calls it)."""
    if not any(isinstance(finder, _MovedFinder) for finder in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
