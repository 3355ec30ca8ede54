"""Partial symmetry detection of one shape, end to end.

The chain (docs/design.md §3, paper §3.4-3.5)::

    shape -> sample (cloud + FPS centres)  (partsym.geometry.cloud)
          -> geodesic patches (S sizes)    (partsym.geometry.patches)
          -> embed all C*S patches         (partsym.detect.embedding)
          -> cosine distance + HDBSCAN     (partsym.detect.cluster)
          -> regions per cluster, refined  (partsym.detect.regions)
          -> duplicates merged, ICP check  (partsym.detect.verify)
          -> region growing                (partsym.detect.grow)

One :class:`~partsym.geometry.geodesic.GeodesicSolver` serves the patches, the
centre neighbourhood and growing. :func:`detect` runs everything for one shape and
returns a :class:`Detection`: the cloud, its patches, the ``(C * S, d)`` patch
features, the ``(C * S,)`` HDBSCAN labels and the accepted :class:`Symmetry`
objects (regions, pairwise d_ICP, transforms, growth). The stage functions
:func:`find_symmetries` (regions + verification) and :func:`grow_symmetries` work
on arrays, so the workflow's jobs call them (or :func:`partsym.detect.grow.grow_regions`)
with artefacts read from disk. :data:`DEFAULT_PARAMS` is the ``detect:`` config
section (:func:`detection_params` merges overrides). :mod:`partsym.detect.output`
writes the files of ``partsym detect``; ``docs/detect.md`` documents the parameters
and the ``symmetries.json`` schema (:mod:`partsym.detect.records`).
"""

from __future__ import annotations

import copy
import logging
import sys
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from partsym.constants import DEFAULT_MODEL, config_defaults
from partsym.detect.components import COMPONENT_CLUSTER, MAX_PIECES, component_hypotheses
from partsym.detect.groups import SymmetryGroup, identify_group
from partsym.detect.grow import Growth, grow_regions
from partsym.detect.merge import complete_orbits, merge_symmetries, region_transforms
from partsym.detect.regions import (
    Hypothesis,
    Refiner,
    centre_neighbourhood,
    copies_match,
    hypotheses_from_labels,
    join_overlapping_regions,
    merge_duplicates,
)
from partsym.detect.select import select_symmetries
from partsym.detect.significance import LIKENESS_MODES, Significance, mark_likenesses
from partsym.detect.verify import REASONS, split_regions, verify_regions
from partsym.errors import InputError
from partsym.geometry.cloud import Cloud, sample_shape
from partsym.geometry.geodesic import GeodesicSolver
from partsym.geometry.patches import WORKER_STATE, PatchSet, compute_patches, run_tasks
from partsym.geometry.pieces import PieceSampler
from partsym.icp.align import Alignment, remember_samples, sample_mark, samples_since

log = logging.getLogger(__name__)


#: The ``detect:`` section of the workflow config's defaults, read from its schema
#: (``partsym/config.schema.yaml``, the one place of every config default).
DEFAULT_PARAMS: dict[str, Any] = config_defaults("detect")


def verification_params(split: bool = False, paper_rule: bool = False) -> dict[str, bool] | None:
    """``partsym detect``'s verification flags as detection parameters.

    Neither: ``None``, the defaults (the paper's rule, split where nothing passes);
    ``split`` (``--split``): split every rejected hypothesis; ``paper_rule``
    (``--paper-rule``): the paper's rule alone.
    """
    if split and paper_rule:
        raise ValueError("--split and --paper-rule exclude each other")
    if split:
        return {"split_rejected": True}
    if paper_rule:
        return {"split_rejected": False, "split_fallback": False}
    return None


def detection_params(params: dict | None = None) -> dict[str, Any]:
    """The defaults updated by ``params`` (nested for ``hdbscan``); unknown keys raise.

    Raises
    ------
    InputError
        An unknown key.
    """
    merged = copy.deepcopy(DEFAULT_PARAMS)
    for key, value in (params or {}).items():
        if key not in merged:
            raise InputError(None, f"unknown detect parameter {key!r}; known: {sorted(merged)}")
        if key == "hdbscan":
            unknown = set(value) - set(merged["hdbscan"])
            if unknown:
                raise InputError(None, f"unknown hdbscan parameters {sorted(unknown)}")
            merged["hdbscan"].update(value)
        else:
            merged[key] = value
    return merged


@dataclass
class Symmetry:
    """One accepted symmetry.

    Attributes
    ----------
    regions : list of (m_i,) int64
        Sorted cloud indices per region; region 0 is the reference.
    pairwise : (R, R) float64
        d_ICP between regions.
    alignments : list of Alignment
        Region 0 onto region ``j`` for ``j = 1 .. R-1`` (cloud coordinates).
    clusters : list of int
        The HDBSCAN clusters that gave these regions.
    growth : Growth or None
        Grown regions and their d_ICP curve (None before or without growing).
    split_from : int or None
        The region count of the rejected hypothesis this group was split from
        (``split_rejected``); None for a hypothesis accepted whole.
    merged_from : list of list of int or None
        The clusters of each hypothesis merged into this one (``merge``,
        :func:`partsym.detect.merge.merge_symmetries`); None if it was not merged.
    whole_pieces : list of bool or None
        Per region, whether it is made of whole mesh pieces, so that its d_ICP
        was computed on their subdivision samples (:mod:`partsym.geometry.pieces`);
        None where no mesh was at hand.
    group : SymmetryGroup or None
        The group named from the copies (:func:`partsym.detect.groups.identify_group`,
        set by :func:`name_groups`); None before naming.
    significance : Significance or None
        Copies by design or a likeness (:mod:`partsym.detect.significance`); None
        where it was not measured (``likenesses: keep``).
    """

    regions: list[np.ndarray]
    pairwise: np.ndarray
    alignments: list[Alignment]
    clusters: list[int]
    growth: Growth | None = None
    split_from: int | None = None
    merged_from: list[list[int]] | None = None
    whole_pieces: list[bool] | None = None
    group: SymmetryGroup | None = None
    significance: Significance | None = None

    @property
    def likeness(self) -> bool:
        """Whether the copies are only alike (slide along the surface, share a place)."""
        return self.significance is not None and self.significance.likeness

    @property
    def copies(self) -> list[np.ndarray]:
        """The regions a user is shown: the grown ones where there are, else the detected."""
        return list(self.growth.regions) if self.growth is not None else list(self.regions)

    @property
    def transforms(self) -> np.ndarray:
        """``(R, 4, 4)`` maps of copy 0 onto each copy: the growth's re-estimate where
        there is one, else the verified alignments'."""
        if self.growth is not None and self.growth.transforms is not None:
            return self.growth.transforms
        return region_transforms(self.alignments)


@dataclass
class Detection:
    """Everything :func:`detect` found for one shape.

    Attributes
    ----------
    cloud : Cloud
    patches : PatchSet
    features : (C * S, d) float32
        Patch embeddings, size-major (:func:`partsym.embedding.patch_rows`).
    labels : (C * S,) int64
        HDBSCAN cluster per patch, ``-1`` for noise.
    symmetries : list of Symmetry
    counts : dict
        Clusters, hypotheses, merged duplicates, rejections by reason.
    params : dict
        The detection parameters used.
    model : dict
        Name and provenance of the embedder.
    timings : dict
        Wall-clock seconds per stage (not written to ``symmetries.json``, which
        must be reproducible byte for byte).
    shape : Shape or None
        The loaded input (:class:`partsym.io.mesh.Shape`, input units), whose
        faces ``cloud.face`` indexes: :mod:`partsym.detect.output` labels and
        colours its faces. None when :func:`detect` was given a :class:`Cloud`.
    """

    cloud: Cloud
    patches: PatchSet
    features: np.ndarray
    labels: np.ndarray
    symmetries: list[Symmetry]
    counts: dict[str, Any]
    params: dict[str, Any]
    model: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)
    # Any, not Shape: this module does not import partsym.io.mesh at module level.
    shape: Any = None


def _progress_bar(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="", disable=not enabled, file=sys.stderr, leave=False)


def find_symmetries(
    points: np.ndarray,
    patches: PatchSet,
    labels: np.ndarray,
    params: dict | None = None,
    *,
    solver: GeodesicSolver | None = None,
    pieces: PieceSampler | None = None,
    split_fallback: bool = False,
    n_jobs: int = 2,
    progress: bool = False,
) -> tuple[list[Symmetry], dict[str, Any]]:
    """Regions per cluster, duplicates merged, ICP-verified (the ``verify`` stage).

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    patches : PatchSet
    labels : (C * S,) int
        Cluster per patch row (size-major), ``-1`` noise.
    params : dict, optional
        Detection parameters (:func:`detection_params`).
    solver : GeodesicSolver, optional
        Reuse one built on ``points``.
    pieces : PieceSampler, optional
        The mesh's separate pieces (:func:`detect` builds it for mesh input): a
        region made of whole pieces is compared in d_ICP by its pieces'
        subdivision samples, not its cloud points, and pieces too small for a
        patch take part in the component hypotheses
        (:mod:`partsym.geometry.pieces`). None: the cloud points alone, as the
        workflow's ``verify`` stage runs.
    split_fallback : bool
        When no hypothesis passes (and ``split_rejected`` is off), split those
        rejected for their distances as ``split_rejected`` would, rather than
        return nothing (``detect.split_fallback``, :func:`detect`'s; the
        workflow's ``verify`` stage keeps the paper's rule).
    n_jobs : int
        ICP threads.
    progress : bool
        A tqdm bar over hypotheses on stderr.

    Returns
    -------
    symmetries : list of Symmetry
        Without growth.
    counts : dict
        ``clusters``, ``hypotheses`` (from the clusters), ``component_hypotheses``
        (:mod:`partsym.detect.components`), ``duplicates_merged``, ``accepted``,
        ``rejected`` (reason -> count), ``split`` (rejected hypotheses that
        ``split_rejected`` or the fallback split into accepted groups, those
        groups, the groups ``split_cover_iou`` left out, and ``fallback``: whether
        the groups come from ``split_fallback``) and
        ``piece_sampled`` (hypotheses with a region compared by piece samples).
    """
    params = detection_params(params)
    points = np.asarray(points, dtype=np.float32)
    labels = np.asarray(labels, dtype=np.int64)
    solver = solver or GeodesicSolver(points)
    neighbourhood = centre_neighbourhood(solver, patches.centres, float(params["neighbourhood"]))
    refiner = Refiner(solver, float(params["refine_epsilon"]), patches.n_fps)
    raw = hypotheses_from_labels(labels, patches, neighbourhood, refiner)
    joined = [join_overlapping_regions(h, float(params["merge_overlap"])) for h in raw]
    hypotheses: list[Hypothesis] = merge_duplicates(joined)
    rejected: Counter[str] = Counter()
    split: dict[str, Any] = {"hypotheses": 0, "groups": 0, "covered": 0, "fallback": False}
    symmetries: list[Symmetry] = []
    with ThreadPoolExecutor(max_workers=max(1, n_jobs)) as pool:
        components: list[Hypothesis] = []
        if params["component_hypotheses"]:
            components = component_hypotheses(
                solver,
                min_points=min(patches.sizes),
                delta_sim=float(params["delta_sim"]),
                seed=int(params["seed"]),
                pool=pool,
                sampler=pieces,
            )
            hypotheses = merge_duplicates(hypotheses + components)
        bar = _progress_bar(len(hypotheses), "verify", progress)
        # one hypothesis per forked process, its pairs one at a time: every core
        # busy whatever the hypotheses' sizes (threads were held to ~1.2 cores of 2
        # by the GIL), and a false one stops at its first failing pair; results in
        # hypothesis order, so n_jobs changes nothing
        clouds = [pieces.clouds(h.regions) if pieces is not None else None for h in hypotheses]
        # Hypotheses of a mesh's whole pieces (pieces joined through pairs of copies):
        # copies among pieces often outnumber max_regions (a grid of 60 bolts), so
        # they are verified up to the pieces compared; and a chain of near copies
        # among them is split whatever ``split_rejected`` says (that rule is about
        # HDBSCAN's clusters of similar patches).
        of_pieces = [pieces is not None and COMPONENT_CLUSTER in h.clusters for h in hypotheses]
        limits = [MAX_PIECES if whole else int(params["max_regions"]) for whole in of_pieces]
        state = {"points": points, "hypotheses": hypotheses, "params": params, "clouds": clouds,
                 "max_regions": limits}  # fmt: skip
        outcomes = []
        unsplit: list[tuple[int, Any]] = []  # rejected for distances, not split

        def split_into(index: int, outcome: Any) -> bool:
            """Add the groups within ``delta_sim`` of a rejected hypothesis; any?"""
            hypothesis = hypotheses[index]
            groups = split_regions(
                points,
                hypothesis.regions,
                delta_sim=float(params["delta_sim"]),
                seed=int(params["seed"]),
                pool=pool,
                known=outcome,
                clouds=clouds[index],
            )
            if groups:
                split["hypotheses"] += 1
                split["groups"] += len(groups)
            for members, group in groups:
                symmetries.append(
                    Symmetry(
                        regions=[hypothesis.regions[k] for k in members],
                        pairwise=group.pairwise,
                        alignments=group.alignments,
                        clusters=hypothesis.clusters,
                        split_from=len(hypothesis.regions),
                    )
                )
            return bool(groups)

        for outcome, samples in run_tasks(_verify_task, range(len(hypotheses)), n_jobs, state):
            # the regions' samples, for merging and orbit completion (forked later)
            remember_samples(samples)
            outcomes.append(outcome)
        for index, (hypothesis, outcome) in enumerate(zip(hypotheses, outcomes, strict=True)):
            bar.update(1)
            if outcome.accepted:
                symmetries.append(
                    Symmetry(
                        regions=hypothesis.regions,
                        pairwise=outcome.pairwise,
                        alignments=outcome.alignments,
                        clusters=hypothesis.clusters,
                    )
                )
                continue
            if outcome.reason == "d_icp above delta_sim":
                if params["split_rejected"] or of_pieces[index]:
                    if split_into(index, outcome):
                        continue
                else:
                    unsplit.append((index, outcome))
            rejected[outcome.reason] += 1
        # The fallback: nothing passed the paper's rule, so report the groups inside
        # the rejected hypotheses that do pass rather than nothing.
        if split_fallback and not symmetries and unsplit:
            split["fallback"] = True
            for index, outcome in unsplit:
                if split_into(index, outcome):
                    rejected[outcome.reason] -= 1
    bar.close()
    if split["groups"]:
        symmetries, split["covered"] = drop_covered_groups(
            symmetries, float(params["split_cover_iou"])
        )
    accepted = len(symmetries)
    merged = {"merged": 0, "groups": 0, "refused": 0, "completed": 0}
    if params["merge"] and len(symmetries) > 1:
        symmetries, found = merge_symmetries(
            points,
            symmetries,
            min_overlap=float(params["merge_overlap"]),
            delta_sim=float(params["delta_sim"]),
            n_jobs=n_jobs,
            pieces=pieces,
        )
        merged.update(found)
    if params["merge"] and symmetries:
        symmetries, merged["completed"] = complete_orbits(
            points,
            symmetries,
            delta_sim=float(params["delta_sim"]),
            max_regions=int(params["max_regions"]),
            n_jobs=n_jobs,
            pieces=pieces,
        )
    if pieces is not None:
        for symmetry in symmetries:
            symmetry.whole_pieces = [pieces.pieces_of(r) is not None for r in symmetry.regions]
    counts = {
        "clusters": int(len(np.unique(labels[labels >= 0]))),
        "hypotheses": len(raw),
        "component_hypotheses": len(components),
        "duplicates_merged": len(raw) + len(components) - len(hypotheses),
        "regions_joined": sum(h is not j for h, j in zip(raw, joined, strict=True)),
        "accepted": accepted,
        "rejected": {reason: int(rejected.get(reason, 0)) for reason in REASONS[1:]},
        "split": split,
        "merge": merged,
        "centre_spacing": neighbourhood.spacing,
        "piece_sampled": sum(c is not None and any(x is not None for x in c) for c in clouds),
    }
    return symmetries, counts


def _verify_task(index: int):
    """:func:`verify_regions` of hypothesis ``index`` (a :func:`run_tasks` worker),
    and the farthest-point samples it made (:func:`~partsym.icp.align.samples_since`)."""
    params = WORKER_STATE["params"]
    mark = sample_mark()
    outcome = verify_regions(
        WORKER_STATE["points"],
        WORKER_STATE["hypotheses"][index].regions,
        delta_sim=float(params["delta_sim"]),
        max_regions=WORKER_STATE["max_regions"][index],
        seed=int(params["seed"]),
        n_jobs=1,
        compose_pairs=bool(params["compose_pairs"]),
        clouds=WORKER_STATE["clouds"][index],
    )
    return outcome, samples_since(mark)


def drop_covered_groups(
    symmetries: list[Symmetry], min_iou: float = 0.5
) -> tuple[list[Symmetry], int]:
    """Leave out split groups that repeat another symmetry (``split_cover_iou``).

    Groups split from different clusters often find the same copies again. A
    split group is dropped when a kept symmetry with at least as many regions
    matches each of its regions, one to one, at point-set IoU >= ``min_iou``.
    Symmetries accepted whole are always kept (overlapping hypotheses are kept
    as in the paper) and are considered first, then groups with more regions,
    then lower max d_ICP.

    Returns
    -------
    symmetries : list of Symmetry
        The kept ones, in their original order.
    dropped : int
    """
    order = sorted(
        range(len(symmetries)),
        key=lambda i: (
            symmetries[i].split_from is not None,
            -len(symmetries[i].regions),
            float(np.nanmax(symmetries[i].pairwise)),
            i,
        ),
    )
    kept: list[int] = []
    for i in order:
        symmetry = symmetries[i]
        if symmetry.split_from is not None and any(
            copies_match(symmetries[k].regions, symmetry.regions, min_iou) for k in kept
        ):
            continue
        kept.append(i)
    return [symmetries[i] for i in sorted(kept)], len(symmetries) - len(kept)


def grow_symmetries(
    solver: GeodesicSolver,
    symmetries: list[Symmetry],
    params: dict | None = None,
    *,
    n_jobs: int = 2,
    progress: bool = False,
    search: str = "coarse",
    normals: np.ndarray | None = None,
) -> list[Symmetry]:
    """Grow every symmetry's regions (the ``grow`` stage); sets ``growth`` in place.

    ``normals`` (the cloud's, ``(n, 3)``) let consistent growth cross creases last
    (:func:`partsym.detect.grow.consistent_points`).

    Returns
    -------
    list of Symmetry
        The same objects.
    """
    params = detection_params(params)
    bar = _progress_bar(len(symmetries), "grow", progress)
    # symmetries grow independently, each in a forked process (read-only solver,
    # inherited; threads were held to ~1.2 cores of 2 by the GIL), its ICP runs
    # (rare: the bound usually settles a growth) in that process; results in
    # order, so they do not depend on n_jobs
    state = {
        "solver": solver,
        "symmetries": symmetries,
        "params": params,
        "search": search,
        "normals": normals,
    }
    growths = run_tasks(_grow_task, range(len(symmetries)), n_jobs, state)
    for symmetry, growth in zip(symmetries, growths, strict=True):
        symmetry.growth = growth
        bar.update(1)
    bar.close()
    return symmetries


def _grow_task(index: int) -> Growth:
    """:func:`grow_regions` of symmetry ``index`` (a :func:`run_tasks` worker)."""
    params, symmetry = WORKER_STATE["params"], WORKER_STATE["symmetries"][index]
    return grow_regions(
        WORKER_STATE["solver"],
        symmetry.regions,
        steps=int(params["grow_steps"]),
        grow_delta=float(params["grow_delta"]),
        search=WORKER_STATE["search"],
        initial_pairwise=symmetry.pairwise,
        seed=int(params["seed"]),
        n_jobs=1,
        method=str(params["grow_method"]),
        transforms=region_transforms(symmetry.alignments),
        normals=WORKER_STATE["normals"],
    )


def cloud_spacing(points: np.ndarray) -> float:
    """Median distance from a point to its nearest neighbour (a stride of at most 4096 points)."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    probe = points[:: max(1, len(points) // 4096)]
    return float(np.median(cKDTree(points).query(probe, k=2)[0][:, 1]))


def name_groups(points: np.ndarray, symmetries: list[Symmetry]) -> list[Symmetry]:
    """Set every symmetry's ``group`` from its copies (:mod:`partsym.detect.groups`).

    Parameters
    ----------
    points : (n, 3) float
        The cloud the regions index.
    symmetries : list of Symmetry
        Named in place (grown copies where there are some).

    Returns
    -------
    list of Symmetry
        The same objects.
    """
    if not symmetries:
        return symmetries
    spacing = cloud_spacing(points)
    for symmetry in symmetries:
        symmetry.group = identify_group(points, symmetry.copies, symmetry.transforms, spacing)
    return symmetries


def detect(
    shape_or_cloud: Any,
    *,
    model: Any = DEFAULT_MODEL,
    params: dict | None = None,
    seed: int = 0,
    n_points: int = 16384,
    n_centres: int = 256,
    sizes: tuple[int, ...] = (512, 1024, 2048),
    grow: bool | None = None,
    n_jobs: int = 2,
    progress: bool = False,
) -> Detection:
    """Detect partial extrinsic symmetries of one shape.

    Parameters
    ----------
    shape_or_cloud : path, Shape or Cloud
        A mesh or point file (or PartNet shape folder), a loaded
        :class:`~partsym.io.mesh.Shape`, or an already sampled :class:`Cloud`
        (then ``n_points``/``n_centres``/``seed`` of sampling are not used).
    model : str, path, PatchEncoder or callable
        See :func:`partsym.embedding.resolve_embedder` (``"pretrained-symcl"``,
        ``"pretrained-symml"``, an encoder file, ``"descriptor"``, a callable).
        Default :data:`partsym.constants.DEFAULT_MODEL`.
    params : dict, optional
        Detection parameters (the config's ``detect:`` section; defaults
        :data:`DEFAULT_PARAMS`).
    seed : int
        Sampling seed.
    n_points, n_centres : int
        Cloud size and patch centres (paper: 65536, 2048).
    sizes : tuple of int
        Patch sizes (paper: 512 .. 8192).
    grow : bool, optional
        Override ``params["grow"]``.
    n_jobs : int
        Worker processes for patches, threads for ICP.
    progress : bool
        tqdm bars on stderr.

    Returns
    -------
    Detection

    Raises
    ------
    InputError
        Unreadable or degenerate input, a missing model, bad parameters.
    """
    from partsym.detect.embedding import embed_patches, resolve_embedder

    params = detection_params(params)
    if grow is not None:
        params["grow"] = bool(grow)
    timings: dict[str, float] = {}
    started = time.perf_counter()

    def lap(name: str, detail: str = "") -> None:
        nonlocal started
        now = time.perf_counter()
        timings[name] = now - started
        started = now
        log.info("%s: %.1f s%s", name, timings[name], f" ({detail})" if detail else "")

    embedder = resolve_embedder(model, batch_size=int(params["batch_size"]))
    if isinstance(shape_or_cloud, Cloud):
        cloud, shape = shape_or_cloud, None
    else:
        from partsym.io import load_any
        from partsym.io.mesh import Shape

        shape = shape_or_cloud if isinstance(shape_or_cloud, Shape) else load_any(shape_or_cloud)
        cloud = sample_shape(shape, n_points, n_centres, seed=seed)
    sizes = tuple(sorted({int(s) for s in sizes}))
    if max(sizes) > len(cloud):
        raise InputError(
            cloud.meta.get("source"),
            f"largest patch size {max(sizes)} exceeds the cloud's {len(cloud)} points",
        )
    lap(
        "sample",
        f"{len(cloud)} points, {len(cloud.centres)} centres from {cloud.meta.get('source')}",
    )
    solver = GeodesicSolver(cloud.points)
    patches = compute_patches(cloud.points, cloud.centres, sizes, solver=solver, n_jobs=n_jobs)
    lap("patches", f"sizes {list(sizes)}")
    from partsym.detect.cluster import cluster_embeddings, import_in_background

    # no workers fork between here and the join
    importing = import_in_background()
    n_rows = len(cloud.centres) * len(sizes)
    bar = _progress_bar(n_rows, "embed", progress)
    try:
        features = embed_patches(
            cloud.points, patches, embedder, batch_size=int(params["batch_size"]),
            progress=bar.update,
        )  # fmt: skip
    finally:
        importing.join()
    bar.close()
    lap("embed", f"{n_rows} patches with {embedder.name}")
    labels = cluster_embeddings(features, **params["hdbscan"])
    lap("cluster", f"{int(labels.max()) + 1} clusters")
    pieces = PieceSampler.from_cloud(shape, cloud) if params["component_hypotheses"] else None
    symmetries, counts = find_symmetries(
        cloud.points, patches, labels, params, solver=solver, pieces=pieces,
        split_fallback=bool(params["split_fallback"]), n_jobs=n_jobs, progress=progress,
    )  # fmt: skip
    lap("verify", f"{len(symmetries)} accepted")
    if params["grow"]:
        grow_symmetries(
            solver, symmetries, params, n_jobs=n_jobs, progress=progress, normals=cloud.normals
        )
    mode = str(params["likenesses"])
    if mode not in LIKENESS_MODES:
        raise InputError(None, f"detect.likenesses must be one of {LIKENESS_MODES}, got {mode!r}")
    explained = 0
    if params["select"]:
        # what a likeness explains goes with it: selection does not read the likeness
        symmetries, explained = select_symmetries(cloud.points, cloud.normals, symmetries)
    name_groups(cloud.points, symmetries)  # the likeness test reads the groups' axes
    if mode != "keep" and symmetries:
        point_piece = None if pieces is None else pieces.point_piece
        if pieces is None and shape is not None and shape.faces is not None:
            if (cloud.face >= 0).all():
                from partsym.geometry.pieces import piece_labels

                point_piece = piece_labels(shape.vertices, shape.faces)[cloud.face]
        mark_likenesses(
            cloud.points, symmetries, cloud_spacing(cloud.points), point_piece, cloud.normals
        )
    likenesses = [s for s in symmetries if s.likeness]
    symmetries = [s for s in symmetries if not s.likeness]
    counts["likenesses"] = len(likenesses)
    if mode == "last":
        symmetries = symmetries + likenesses  # ranked after every symmetry, marked
    counts["explained"] = explained
    lap(
        "grow",
        f"{len(symmetries)} kept, {explained} explained by another, "
        f"{len(likenesses)} likenesses {'left out' if mode == 'drop' else 'ranked last'}",
    )
    model_info = {"name": embedder.name, **embedder.info}
    return Detection(
        cloud, patches, features, labels, symmetries, counts, params, model_info, timings, shape
    )
