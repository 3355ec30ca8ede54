"""The workflow config as frozen dataclasses, one per section.

The schema, ``partsym/config.schema.yaml`` (package data; the Snakefile validates
against the same file through the link ``workflow/schemas/config.schema.yaml``), is
the one place of every key, its type, range, default and meaning. This module
declares only the *shape* of each section; :meth:`Config.from_dict` fills in the
schema's defaults exactly as Snakemake's ``validate(..., set_default=True)`` does,
validates, checks the rules that span sections, and returns the typed view::

    from partsym.config import Config, load_config

    config = Config.from_dict({"icp": {"patches": 64}})   # the rest: defaults
    config.icp.patches, config.detect.delta_sim            # 64, the default δ_sim
    config.to_dict()        # the plain dict Snakemake holds for the same config
    load_config("config/config.yaml", "config/paper.yaml")  # files merged in order

Lists become tuples and free-form mappings (``annotate.delta_sym``,
``bench.thresholds``) read-only mappings, so nothing of a ``Config`` changes;
:meth:`Config.to_dict` gives lists and dicts back. ``tests/test_config.py`` checks
that every dataclass has exactly its schema section's keys, so a key added to the
schema without its field (or the other way round) fails there.

``python -m partsym.config [FILE ...]`` prints the merged config with every
default filled in (no file: the defaults alone).
"""

from __future__ import annotations

import copy
import dataclasses
import os
import sys
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from partsym.constants import apply_defaults, config_schema
from partsym.errors import InputError

__all__ = [
    "AnnotateConfig",
    "BatchingConfig",
    "BenchConfig",
    "CalibrationGrid",
    "Config",
    "DatasetConfig",
    "DetectConfig",
    "HdbscanConfig",
    "IcpConfig",
    "PatchesConfig",
    "SampleConfig",
    "SymclConfig",
    "SymmlConfig",
    "TrainConfig",
    "ViewsConfig",
    "load_config",
    "merge_configs",
]


class _Section:
    """Shared by every section: built from (and back to) its part of the config dict."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]):
        """The section from its (defaults-filled) dict; nested sections recursively."""
        hints = typing.get_type_hints(cls)
        values = {}
        # Every section is a dataclass; this mixin itself is not, hence the ignores.
        for field in dataclasses.fields(cls):  # type: ignore[arg-type]
            value = data[field.name]
            kind = hints[field.name]
            if isinstance(kind, type) and issubclass(kind, _Section):
                value = kind.from_dict(value)
            else:
                value = _frozen(value)
            values[field.name] = value
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """The plain (JSON-able) dict of this section: lists and dicts again."""
        return {
            field.name: _thawed(getattr(self, field.name))
            for field in dataclasses.fields(self)  # type: ignore[arg-type]
        }


def _frozen(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, Mapping):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    return value


def _thawed(value: Any) -> Any:
    if isinstance(value, _Section):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_thawed(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _thawed(v) for k, v in value.items()}
    return value


# ------------------------------------------------------------------ sections
# Field order = the schema's key order; no defaults here (they are the schema's).
@dataclass(frozen=True)
class DatasetConfig(_Section):
    kind: str
    root: str | None
    categories: tuple[str, ...]
    splits: tuple[str, ...]
    per_category: int | Mapping[str, int]
    seed: int


@dataclass(frozen=True)
class BatchingConfig(_Section):
    shapes_per_job: int
    detect_shapes_per_job: int


@dataclass(frozen=True)
class SampleConfig(_Section):
    points: int
    centres: int
    seed: int


@dataclass(frozen=True)
class PatchesConfig(_Section):
    method: str
    sizes: tuple[int, ...]
    points_per_patch: int


@dataclass(frozen=True)
class ViewsConfig(_Section):
    counts: tuple[int, ...]
    offset: bool
    anisotropic: bool
    reflection: bool
    seed: int


@dataclass(frozen=True)
class IcpConfig(_Section):
    patches: int
    size: int
    restarts: int
    max_iter: int
    method: str
    seed: int
    row_block: int


@dataclass(frozen=True)
class CalibrationGrid(_Section):
    start: float
    stop: float
    num: int


@dataclass(frozen=True)
class AnnotateConfig(_Section):
    points_per_part: int
    max_parts: int
    seed: int
    delta_sym: Mapping[str, float | None]
    calibration_grid: CalibrationGrid


@dataclass(frozen=True)
class SymclConfig(_Section):
    epochs: int
    batch_size: int
    lr: float
    weight_decay: float
    temperature: float
    pairs_per_epoch: int | None
    warmup_epochs: float


@dataclass(frozen=True)
class SymmlConfig(_Section):
    init: str
    epochs: int
    batch_patches: int
    batches_per_shape: int
    shapes_per_epoch: int | None
    lr: float
    weight_decay: float
    warmup_epochs: float


@dataclass(frozen=True)
class TrainConfig(_Section):
    device: str
    seed: int
    encoder: str
    checkpoint_every: int
    mix: str | None
    symcl: SymclConfig
    symml: SymmlConfig


@dataclass(frozen=True)
class HdbscanConfig(_Section):
    min_cluster_size: int
    min_samples: int
    cluster_selection_epsilon: float
    scale_with_patches: bool
    max_cluster_share: float


@dataclass(frozen=True)
class DetectConfig(_Section):
    batch_size: int
    hdbscan: HdbscanConfig
    neighbourhood: float
    refine_epsilon: float
    delta_sim: float
    compose_pairs: bool
    component_hypotheses: bool
    max_regions: int
    split_rejected: bool
    split_fallback: bool
    split_cover_iou: float
    merge: bool
    merge_overlap: float
    grow: bool
    grow_steps: int
    grow_delta: float
    grow_method: str
    likenesses: str
    select: bool
    seed: int


@dataclass(frozen=True)
class BenchConfig(_Section):
    models: tuple[str, ...]
    part_points: int
    iou_points: int
    oracle_shapes: int
    oracle_patches: int
    sweep_points: int
    sweep_criterion: str
    min_models_fraction: float
    thresholds: Mapping[str, float]
    render_shapes: int
    report_categories: tuple[str, ...]


@dataclass(frozen=True)
class Config(_Section):
    """The whole workflow config (see the module notes)."""

    run: str
    dataset: DatasetConfig
    batching: BatchingConfig
    sample: SampleConfig
    patches: PatchesConfig
    views: ViewsConfig
    icp: IcpConfig
    annotate: AnnotateConfig
    train: TrainConfig
    detect: DetectConfig
    bench: BenchConfig

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None = None, *, validate: bool = True):
        """The config from a dict as Snakemake holds it (``config``): the schema's
        defaults filled into a copy, validated, the cross-section rules checked.

        Raises
        ------
        InputError
            A value the schema refuses, or a rule across sections broken
            (``icp.size must be one of patches.sizes``, ...).
        """
        filled = with_defaults(data)
        if validate:
            validate_config(filled)
        config = super().from_dict(filled)
        if validate:
            config.check()
        return config

    @classmethod
    def defaults(cls) -> Config:
        """The config of the schema's defaults alone."""
        return cls.from_dict({})

    def check(self) -> None:
        """The rules the schema cannot say, across sections.

        Raises
        ------
        InputError
            The first rule broken, in words naming the keys.
        """
        if len(self.views.counts) != len(self.patches.sizes):
            raise InputError(None, "views.counts needs one entry per patches.sizes entry")
        if self.icp.size not in self.patches.sizes:
            raise InputError(None, "icp.size must be one of patches.sizes")
        if self.icp.patches > self.sample.centres:
            raise InputError(None, "icp.patches may not exceed sample.centres")
        if max(self.patches.sizes) > self.sample.points:
            raise InputError(None, "patches.sizes may not exceed sample.points")


# ------------------------------------------------------------------ functions
def with_defaults(data: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A copy of ``data`` with every default of the schema filled in."""
    return apply_defaults(copy.deepcopy(dict(data or {})), config_schema())


def validate_config(data: Mapping[str, Any]) -> None:
    """Validate a (defaults-filled) config against the schema.

    Raises
    ------
    InputError
        The first problem, as ``config <key path>: <message>``.
    """
    import jsonschema

    validator = jsonschema.Draft202012Validator(config_schema())
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        error = errors[0]
        where = ".".join(str(p) for p in error.absolute_path) or "(top level)"
        raise InputError(None, f"config {where}: {error.message}")


def merge_configs(*configs: Mapping[str, Any]) -> dict[str, Any]:
    """Configs merged in order, later keys winning, nested sections merged key by key
    (as Snakemake merges ``configfile:`` and ``--configfile`` overlays)."""
    merged: dict[str, Any] = {}
    for config in configs:
        _merge_into(merged, config)
    return merged


def _merge_into(target: dict[str, Any], overlay: Mapping[str, Any]) -> None:
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(target.get(key), dict):
            _merge_into(target[key], value)
        else:
            target[key] = copy.deepcopy(value)


def load_config(*paths: str | os.PathLike) -> Config:
    """The config of YAML files merged in order (e.g. ``config/config.yaml`` and
    overlays), defaults filled in from the schema.

    Raises
    ------
    InputError
        A file that is missing or not a YAML mapping, or an invalid config.
    """
    import yaml

    configs = []
    for path in paths:
        try:
            with open(path, encoding="utf-8") as handle:
                loaded = yaml.safe_load(handle)
        except OSError as error:
            raise InputError(path, f"cannot read config ({error.strerror})") from None
        except yaml.YAMLError as error:
            raise InputError(path, f"not YAML ({error})") from None
        if loaded is None:
            loaded = {}
        if not isinstance(loaded, dict):
            raise InputError(path, "a config file must hold a mapping of sections")
        configs.append(loaded)
    return Config.from_dict(merge_configs(*configs))


def main(argv: list[str] | None = None) -> int:
    """Print the merged config of the given files with every default filled in."""
    import yaml

    try:
        config = load_config(*(sys.argv[1:] if argv is None else argv))
    except InputError as error:
        print(f"partsym.config: error: {error}", file=sys.stderr)
        return 2
    sys.stdout.write(yaml.safe_dump(config.to_dict(), sort_keys=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
