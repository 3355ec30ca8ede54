"""The method's numeric constants, each defined once (docs/design.md §3).

Their users import them from here: the d_ICP definition
(:mod:`partsym.icp.align`), verification and region growing
(:mod:`partsym.detect.verify`, :mod:`partsym.detect.grow`), the scripts and
benchmarks. Old names stay importable where they were public
(``partsym.icp.DELTA_SIM``, ``partsym.icp.align.ICP_POINTS``): those modules
re-export these objects. :mod:`partsym.geometry.patches` still defines its own
``PATCH_POINTS``, to be replaced by this one; ``tests/test_config.py`` checks that
the two agree.

The workflow config's *defaults* are not restated here: they are in its schema,
``partsym/config.schema.yaml`` (package data), the one place of every config
default. :func:`config_defaults` reads them for :mod:`partsym.config` (the typed
config) and for :data:`partsym.detect.DEFAULT_PARAMS`; it lives here, in the
lowest layer, because ``partsym.detect`` may not import the workflow layer that
:mod:`partsym.config` belongs to. Where a config default is one of the constants
above (``detect.delta_sim`` = :data:`DELTA_SIM`, ``detect.grow_delta`` =
:data:`GROW_DELTA`, ...), ``tests/test_config.py`` checks that the two agree.
This module imports nothing from partsym, so every layer may use it.
"""

from __future__ import annotations

import copy
import functools
from importlib import resources
from typing import Any

# ------------------------------------------------------------------ d_ICP (§3)
#: Points per cloud after farthest point sampling, inside every d_ICP: both
#: clouds are reduced to this many points and normalised before aligning.
ICP_POINTS = 512

#: Initial orthogonal matrices per d_ICP: the eight sign matrices diag(±1, ±1, ±1),
#: then uniform random rotations times a sign matrix (config ``icp.restarts``).
ICP_RESTARTS = 30

#: Most point-to-point ICP iterations from one initial matrix (config ``icp.max_iter``).
ICP_MAX_ITER = 100

# ----------------------------------------------------------- detection (§3.5)
#: The patch embedding ``partsym detect`` and :func:`partsym.detect.detect` use
#: unless told otherwise: the model with the best retrieval on the real-mesh set
#: (``benchmarks/bench_retrieval.py --real``; the table is in README and
#: docs/training.md). Changing it is a measured decision, not a preference.
DEFAULT_MODEL = "descriptor"

#: δ_sim: a symmetry hypothesis is accepted when the largest d_ICP between two of
#: its regions is at most this (paper eq. 9; config ``detect.delta_sim``). Also the
#: retrieval metrics' "symmetric pair" threshold on d_ICP during training.
DELTA_SIM = 0.005

#: Real data has no constructed groups: δ_sym is placed at the gap of the part-pair
#: d_ICP density (:func:`partsym.annotate.groups.gap_threshold`), searched in this
#: window, from below the floor of two samplings of one part (about 0.0005-0.001
#: at 4096 points a part) to just past DELTA_SIM, on a density of log10 d_ICP of
#: this bandwidth in decades.
GAP_WINDOW = (10**-3.5, 10**-2.25)
GAP_BANDWIDTH = 0.08

#: Region growing keeps the largest step whose maximal pairwise d_ICP is at most
#: this bound (paper §3.5; config ``detect.grow_delta``).
GROW_DELTA = 0.01

#: Geodesic thresholds, evenly spaced in [0, d_geo_max], that region growing
#: tries (paper §3.5; config ``detect.grow_steps``).
GROW_STEPS = 100

# ------------------------------------------------------------- patches (§3.1)
#: Points the encoder sees per patch: every patch (and SymCL view) is reduced to
#: this many points by farthest point sampling (config ``patches.points_per_patch``).
PATCH_POINTS = 512


# ------------------------------------------------------- the config's defaults
#: The workflow config schema, package data of ``partsym``: the one place of every
#: config key's default (``workflow/schemas/config.schema.yaml`` links to it).
CONFIG_SCHEMA = "config.schema.yaml"


@functools.cache
def _schema_text() -> str:
    return resources.files("partsym").joinpath(CONFIG_SCHEMA).read_text(encoding="utf-8")


def config_schema() -> dict[str, Any]:
    """The config schema (a fresh copy: callers may change it)."""
    import yaml

    return yaml.safe_load(_schema_text())


def apply_defaults(instance: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """Fill ``instance`` in place with the schema's defaults, as Snakemake's ``validate``
    (``set_default=True``) does: a missing key gets its ``default``; an object,
    given or defaulted, then gets its own properties' defaults. Returns ``instance``.
    """
    for name, sub in schema.get("properties", {}).items():
        if name not in instance and "default" in sub:
            instance[name] = copy.deepcopy(sub["default"])
        if isinstance(instance.get(name), dict) and "properties" in sub:
            apply_defaults(instance[name], sub)
    return instance


def config_defaults(section: str | None = None) -> Any:
    """The config's defaults, from the schema: the whole config, or one ``section``
    (``"detect"``: what :data:`partsym.detect.DEFAULT_PARAMS` is). A fresh copy."""
    defaults = apply_defaults({}, config_schema())
    return defaults if section is None else defaults[section]
