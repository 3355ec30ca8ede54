"""Seeds and cache keys that make every artefact reproducible and addressable.

A stage's artefacts live under ``results/cache/<stage>/<key>/``, where the key
hashes the stage's own parameters and the key of the stage it reads from. Two
configs that agree on a stage and everything upstream share its artefacts; any
change upstream gives a new key, so results of different configs never mix.
"""

from __future__ import annotations

import hashlib
import json
import zlib

import numpy as np

#: Bump a stage's entry when its artefact format or algorithm changes meaning.
STAGE_VERSIONS = {"data": 1, "sample": 1}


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


def derive_seed(seed: int, *keys: str | int) -> int:
    """A 32-bit seed for one item (a shape, a stage) derived from a global seed.

    Stable across Python runs and platforms (it does not use ``hash()``), so
    each shape's random draws do not depend on which other shapes are present.
    """
    words = [int(seed) & 0xFFFFFFFF]
    words += [zlib.crc32(str(key).encode()) for key in keys]
    return int(np.random.SeedSequence(words).generate_state(1)[0])
