"""Seeds, cache keys, and the one table of what each stage's results depend on.

A stage's artefacts live under ``results/cache/<stage>/<key>/``, where the key
hashes the stage's own parameters and the key of the stage it reads from. Two
configs that agree on a stage and everything upstream share its artefacts; any
change upstream gives a new key, so results of different configs never mix.

:data:`STAGE_PARAMS` says, once, which config entries make up a stage's
parameters. The same dict, :func:`stage_params`, is hashed into the stage's key
(:func:`cache_keys`, :func:`detect_keys`) *and* given to its Snakemake rule as
``params:``, so the rule reruns (Snakemake's ``params`` trigger) exactly when its
key's inputs change. Entries that change how a job runs but not what it writes
(:data:`OPERATIONAL`: ``icp.row_block``, ``detect.batch_size``, ...) are in no key
and in no rule's params; the shims read them from ``snakemake.config``, which is
not a rerun trigger.
"""

from __future__ import annotations

import copy
import hashlib
import json
import zlib
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

#: Bump a stage's entry when its artefact format or algorithm changes meaning.
#: ``data`` 2: the synthetic generator's templates made separable by d_ICP
#: (``synthetic.GENERATOR_VERSION`` 2); 3: storage furniture's too (version 3). The
#: shapes differ, so every cache downstream moves.
STAGE_VERSIONS = {"data": 3, "sample": 1}

#: A stage's parameters: a config path ``"section.key"`` (that value, whole), or a
#: mapping of parameter names to such specs (a dict of the resolved values).
Spec: TypeAlias = str | Mapping[str, "Spec"]


def _fields(section: str, *names: str) -> dict[str, Spec]:
    """``{name: "section.name"}`` for each name: a section's keys under their own names."""
    return {name: f"{section}.{name}" for name in names}


#: The d_ICP settings of a matrix computed outside the icp stage (the annotate
#: stage's part matrices, the ICP oracle's patch matrices).
ICP_RUN = _fields("icp", "restarts", "max_iter", "method", "seed")

#: What every trained encoder depends on besides its method's own section.
TRAIN_COMMON = _fields("train", "device", "seed", "encoder", "checkpoint_every")

#: Stage -> its parameters. Per-shape and per-model stages (the first block) name
#: their cache folder with :func:`stage_key` of exactly this dict (plus the
#: upstream key); the table stages (second block) have no cache key, and this is
#: what their rule's params give the job. The layout of each dict is the one the
#: keys have always hashed, so the keys of every existing config are unchanged.
STAGE_PARAMS: dict[str, Spec] = {
    "data": _fields("dataset", "kind", "root", "categories", "splits", "per_category", "seed"),
    "sample": _fields("sample", "points", "centres", "seed"),
    "patches": _fields("patches", "method", "sizes", "points_per_patch"),
    "views": _fields("views", "counts", "offset", "anisotropic", "reflection", "seed"),
    "icp": _fields("icp", "patches", "size", "restarts", "max_iter", "method", "seed"),
    # Shapes with more than max_parts parts are skipped, so max_parts belongs here.
    "parts": {**_fields("annotate", "points_per_part", "max_parts", "seed"), "icp": ICP_RUN},
    # The thresholds (given or calibrated on this grid) decide the ground truth.
    "gt": _fields("annotate", "delta_sym", "calibration_grid"),
    "symcl": {**TRAIN_COMMON, "symcl": "train.symcl"},
    "symml": {**TRAIN_COMMON, "symml": "train.symml"},
    "untrained": _fields("train", "seed", "encoder"),
    # embed: the model alone ({"model": name}, see detect_keys); its upstream keys
    # cover the patches and the encoder.
    "embed": {},
    "cluster": "detect.hdbscan",
    # The ICP oracle clusters the d_ICP matrix of the first bench.oracle_patches
    # patches of size icp.size (O(n^2) ICP runs, so only a subset of the patches).
    "oracle_cluster": {
        "hdbscan": "detect.hdbscan",
        "patches": "bench.oracle_patches",
        "size": "icp.size",
        "icp": ICP_RUN,
    },
    "verify": _fields(
        "detect",
        "neighbourhood",
        "refine_epsilon",
        "delta_sim",
        "compose_pairs",
        "component_hypotheses",
        "max_regions",
        "split_rejected",
        "split_cover_iou",
        "merge",
        "merge_overlap",
        "seed",
    ),
    "grow": _fields("detect", "grow_steps", "grow_delta", "grow_method", "seed"),
    # The other dataset whose train split joins training (train.mix): its keys, not
    # its path, are hashed into both encoders' keys (cache_keys(..., mix=...)).
    "mix": "train.mix",
    # ---- table stages: no cache key (their outputs are per run)
    "pspsb": _fields(
        "bench",
        "part_points",
        "iou_points",
        "sweep_points",
        "sweep_criterion",
        "min_models_fraction",
        "thresholds",
    ),
    "psb": {"grown": "detect.grow"},
    # The settings listed at the end of the report.
    "report": {
        "run": "run",
        "grow_delta": "detect.grow_delta",
        "delta_sim": "detect.delta_sim",
        "bench": "bench",
    },
}

#: Config entries in no stage's parameters: they decide how a job runs (how often
#: ICP progress is saved, patches per encoder call, shapes per job), never what
#: its artefacts hold. Everything else the schema has is in STAGE_PARAMS or decides
#: which jobs and shapes there are (``bench.models``, ``bench.oracle_shapes``, ...:
#: the rules' inputs); ``tests/workflow/test_keys.py`` checks that.
OPERATIONAL = (
    "icp.row_block",
    "detect.batch_size",
    "batching.shapes_per_job",
    "batching.detect_shapes_per_job",
    # partsym detect's choice of what to report; the workflow scores every grown symmetry
    "detect.select",
    "detect.likenesses",
    # partsym detect's fallback where nothing passes; the workflow keeps the paper's rule
    "detect.split_fallback",
)

#: Cache folders of the detection stages (``results/cache/<stage>/<model>/<key>``).
DETECT_KEY_STAGES = ("embed", "clusters", "symmetries", "grown")


def _resolve(config: Mapping[str, Any], spec: Spec) -> Any:
    if isinstance(spec, str):
        value: Any = config
        for part in spec.split("."):
            value = value[part]
        return copy.deepcopy(value)
    return {name: _resolve(config, sub) for name, sub in spec.items()}


def stage_params(config: Mapping[str, Any], stage: str) -> Any:
    """The parameters of ``stage`` (:data:`STAGE_PARAMS`) in a config dict.

    A fresh copy: the caller may change it without touching ``config``.
    """
    return _resolve(config, STAGE_PARAMS[stage])


def spec_paths(spec: Spec) -> list[str]:
    """The config paths a spec reads, in order (a path covers everything below it)."""
    if isinstance(spec, str):
        return [spec]
    return [path for sub in spec.values() for path in spec_paths(sub)]


def stage_key(stage: str, params: object, upstream: str = "", length: int = 10) -> str:
    """Short hash naming a stage's cache folder.

    Parameters
    ----------
    stage : str
        Stage name (``"sample"``).
    params : JSON-serialisable
        The stage's own parameters.
    upstream : str
        Key of the stage whose artefacts this one reads ("" for the first).
    length : int
        Hex digits kept.

    Returns
    -------
    str
    """
    blob = json.dumps(
        {
            "stage": stage,
            "version": STAGE_VERSIONS.get(stage, 1),
            "params": params,
            "upstream": upstream,
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:length]


def cache_keys(config: Mapping[str, Any], mix: Mapping[str, str] | None = None) -> dict[str, str]:
    """The cache key of every per-shape stage and encoder of a (defaults-filled) config.

    ``data, sample, patches, views, icp, parts, gt, symcl, symml, untrained``; each
    hashes :func:`stage_params` and the keys of the stages it reads. Validation
    reads the val split's ICP matrices, so the icp key is upstream of both trained
    encoders; SymML started from SymCL has SymCL's key upstream too. With
    ``train.mix`` set, ``mix`` gives the other config's keys (:func:`cache_keys` of
    it), whose ``data``, ``views`` and ``icp`` keys are upstream of both encoders.
    """
    if config["train"]["mix"] is not None and mix is None:
        raise ValueError("train.mix is set: pass the keys of its config as mix=")

    def key(stage: str, upstream: str = "") -> str:
        return stage_key(stage, stage_params(config, stage), upstream)

    data_params = stage_params(config, "data")
    if config["dataset"]["kind"] == "furniture":
        # The builder's constants decide the shapes as much as the config does.
        from partsym.datasets.furniture import BUILD_PARAMS

        data_params = {**data_params, "furniture": BUILD_PARAMS}
    keys = {"data": stage_key("data", data_params)}
    keys["sample"] = key("sample", keys["data"])
    keys["patches"] = key("patches", keys["sample"])
    keys["views"] = key("views", keys["patches"])
    keys["icp"] = key("icp", keys["patches"])
    keys["parts"] = key("parts", keys["data"])
    gt_params = stage_params(config, "gt")
    if config["dataset"]["kind"] != "synthetic":
        # Without constructed groups a category left out is placed at the gap.
        from partsym.constants import GAP_BANDWIDTH, GAP_WINDOW

        gap = {"rule": "deepest_valley", "window": list(GAP_WINDOW), "bandwidth": GAP_BANDWIDTH}
        gt_params = {**gt_params, "gap": gap}
    keys["gt"] = stage_key("gt", gt_params, keys["parts"])
    # the mixed-in dataset's training data, when there is one (else nothing: the
    # keys of configs without it are as they always were)
    mixed = (
        ""
        if mix is None or config["train"]["mix"] is None
        else mix["data"] + mix["views"] + mix["icp"]
    )
    keys["symcl"] = key("symcl", keys["views"] + keys["icp"] + mixed)
    from_symcl = config["train"]["symml"]["init"] == "symcl"
    keys["symml"] = key("symml", keys["icp"] + (keys["symcl"] if from_symcl else "") + mixed)
    keys["untrained"] = key("untrained")
    return keys


#: The sections a config mixed in by ``train.mix`` must share with the config: its
#: view pairs and ICP matrices are made by them.
MIX_SHARED_SECTIONS = ("sample", "patches", "views", "icp")


def mix_config(config: Mapping[str, Any], base_dir: str | Path) -> dict[str, Any] | None:
    """The (defaults-filled) config that ``train.mix`` names, or None when unset.

    Parameters
    ----------
    config : mapping
        A defaults-filled config.
    base_dir : path
        The repository (workflow) root: ``config/config.yaml`` is merged under the
        overlay, and a relative ``train.mix`` is read from here.

    Raises
    ------
    InputError
        When the overlay cannot be read, mixes in another config itself, or
        differs from ``config`` in one of :data:`MIX_SHARED_SECTIONS`.
    """
    from partsym.config import load_config
    from partsym.errors import InputError

    name = config["train"]["mix"]
    if name is None:
        return None
    path = Path(name) if Path(name).is_absolute() else Path(base_dir) / name
    other = load_config(Path(base_dir) / "config" / "config.yaml", path).to_dict()
    if other["train"]["mix"] is not None:
        raise InputError(path, "train.mix: a config mixed in may not mix in another itself")
    for section in MIX_SHARED_SECTIONS:
        if other[section] != config[section]:
            raise InputError(
                path,
                f"train.mix: its {section} section differs from this config's, so its "
                "training data does not fit",
            )
    return other


#: The shipped encoders (``partsym/weights``) the workflow can benchmark beside the
#: ones it trains (``bench.models``). No stage makes them, so their cache key is
#: their content's: shipping new weights reruns their detections, nothing else.
SHIPPED_MODELS = (
    "pretrained-symcl",
    "pretrained-symml",
    "pretrained-symcl-vn",
    "pretrained-symml-vn",
)


def shipped_model_key(name: str, path: str | None = None) -> str:
    """The cache key of shipped weights: the first 10 hex digits of their SHA-256.

    The file is ``path``, by default ``partsym/weights/{name}.pt`` of the imported
    package, where :func:`partsym.nn.weights.shipped_weights_path` finds it (not
    imported here: it imports torch, and the Snakefile computes keys at every parse).
    """
    if name not in SHIPPED_MODELS:
        raise KeyError(f"{name!r} is not one of the shipped models {SHIPPED_MODELS}")
    if path is None:
        data = resources.files("partsym").joinpath("weights", f"{name}.pt").read_bytes()
    else:
        with open(path, "rb") as handle:
            data = handle.read()
    return hashlib.sha256(data).hexdigest()[:10]


def detect_keys(
    config: Mapping[str, Any],
    patch_key: str,
    model_keys: Mapping[str, str],
    models: Iterable[str],
) -> dict[str, dict[str, str]]:
    """Cache keys ``stage -> model -> key`` of the detection stages (:data:`DETECT_KEY_STAGES`).

    ``embed`` hashes the model name over the patches' key and the encoder's key
    (``model_keys``; ``"descriptor"`` for the hand-crafted baseline; for a shipped
    model not in ``model_keys``, :func:`shipped_model_key`); ``clusters``,
    ``symmetries`` and ``grown`` hash the ``cluster``, ``verify`` and ``grow``
    parameters over the stage before. The oracle (``"oracle"``) has no embedding:
    its clusters hash ``oracle_cluster`` over the patches' key.
    """
    keys: dict[str, dict[str, str]] = {stage: {} for stage in DETECT_KEY_STAGES}
    for model in models:
        if model == "oracle":
            clusters = stage_key(
                "oracle_cluster", stage_params(config, "oracle_cluster"), patch_key
            )
        else:
            if model == "descriptor":
                upstream = "descriptor"
            elif model in SHIPPED_MODELS and model not in model_keys:
                upstream = shipped_model_key(model)
            else:
                upstream = model_keys[model]
            embed = stage_key("embed", {"model": model}, patch_key + upstream)
            keys["embed"][model] = embed
            clusters = stage_key("cluster", stage_params(config, "cluster"), embed)
        keys["clusters"][model] = clusters
        keys["symmetries"][model] = stage_key("verify", stage_params(config, "verify"), clusters)
        keys["grown"][model] = stage_key(
            "grow", stage_params(config, "grow"), keys["symmetries"][model]
        )
    return keys


def derive_seed(seed: int, *keys: str | int) -> int:
    """A 32-bit seed for one item (a shape, a stage) derived from a global seed.

    Stable across Python runs and platforms (it does not use ``hash()``), so
    each shape's random draws do not depend on which other shapes are present.
    """
    words = [int(seed) & 0xFFFFFFFF]
    words += [zlib.crc32(str(key).encode()) for key in keys]
    return int(np.random.SeedSequence(words).generate_state(1)[0])
