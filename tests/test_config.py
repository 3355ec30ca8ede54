"""The config: one place of the defaults (the schema), its dataclasses, its users."""

from __future__ import annotations

import copy
import dataclasses
import typing
from pathlib import Path

import pytest
import yaml

from partsym import constants
from partsym.config import Config, load_config, merge_configs, validate_config, with_defaults
from partsym.constants import config_defaults, config_schema
from partsym.errors import InputError

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO / "src" / "partsym" / "config.schema.yaml"
CONFIGS = [
    REPO / "config" / "paper.yaml",
    REPO / "config" / "furniture.yaml",
    REPO / "config" / "furniture_heads.yaml",
    REPO / "config" / "furniture_mixed.yaml",
    REPO / "config" / "furniture_heads_mixed.yaml",
    REPO / "config" / "furniture_quick.yaml",
    *sorted((REPO / "config" / "ablations").glob("*.yaml")),
]


def sections(cls=Config, prefix=""):
    """(key path, dataclass) of every section dataclass below ``cls``."""
    found = [(prefix, cls)]
    for field in dataclasses.fields(cls):
        kind = typing.get_type_hints(cls)[field.name]
        if dataclasses.is_dataclass(kind):
            found += sections(kind, f"{prefix}{field.name}.")
    return found


def schema_at(path: str) -> dict:
    schema = config_schema()
    for part in filter(None, path.split(".")):
        schema = schema["properties"][part]
    return schema


def test_the_workflow_validates_against_the_package_schema():
    """One file: the Snakefile's schema path links to the package data."""
    workflow_schema = REPO / "workflow" / "schemas" / "config.schema.yaml"
    assert workflow_schema.resolve() == SCHEMA.resolve()
    pyproject = (REPO / "pyproject.toml").read_text()
    assert '"config.schema.yaml"' in pyproject.split("[tool.setuptools.package-data]")[1]


@pytest.mark.parametrize(("path", "cls"), sections(), ids=lambda x: x if isinstance(x, str) else "")
def test_each_dataclass_has_exactly_its_schema_section(path, cls):
    fields = [f.name for f in dataclasses.fields(cls)]
    assert fields == list(schema_at(path.rstrip("."))["properties"])


def test_snakemake_fills_the_same_defaults():
    from snakemake.utils import validate

    for data in ({}, {"icp": {"patches": 8}, "detect": {"hdbscan": {"min_samples": 3}}}):
        filled = copy.deepcopy(data)
        validate(filled, str(SCHEMA), set_default=True)
        assert filled == with_defaults(data) == Config.from_dict(data).to_dict()


def test_the_config_the_schema_and_detection_agree():
    """The default run, the schema's defaults and partsym.detect.DEFAULT_PARAMS."""
    from partsym.detect import DEFAULT_PARAMS

    defaults = Config.defaults()
    assert DEFAULT_PARAMS == defaults.detect.to_dict() == config_defaults("detect")
    assert DEFAULT_PARAMS == {
        "batch_size": 256,
        "hdbscan": {"min_cluster_size": 4, "min_samples": 2, "cluster_selection_epsilon": 0.0,
                    "scale_with_patches": True, "max_cluster_share": 0.5},
        "neighbourhood": 1.5, "refine_epsilon": 2.0, "delta_sim": 0.005, "compose_pairs": True,
        "component_hypotheses": True, "max_regions": 30,
        "split_rejected": False, "split_fallback": True, "split_cover_iou": 0.5, "merge": True,
        "merge_overlap": 0.5,
        "grow": True, "grow_steps": 100,
        "grow_delta": 0.01, "grow_method": "consistent", "likenesses": "last", "select": True,
        "seed": 0,
    }  # fmt: skip
    # config/config.yaml restates no default: it holds only the default run's choices.
    run = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    restated = [
        key for key, value in run.items()
        if key != "run" and with_defaults({key: value})[key] == config_defaults()[key]
    ]  # fmt: skip
    assert not restated, f"config/config.yaml restates the schema's defaults of {restated}"
    assert load_config(REPO / "config" / "config.yaml") == defaults


def test_method_constants_are_the_schema_defaults():
    defaults = Config.defaults()
    assert defaults.detect.delta_sim == constants.DELTA_SIM
    assert defaults.detect.grow_delta == constants.GROW_DELTA
    assert defaults.detect.grow_steps == constants.GROW_STEPS
    assert defaults.icp.restarts == constants.ICP_RESTARTS
    assert defaults.icp.max_iter == constants.ICP_MAX_ITER
    assert defaults.patches.points_per_patch == constants.PATCH_POINTS


def test_old_constant_names_still_import():
    import partsym.icp
    import partsym.icp.align
    from partsym.geometry import patches

    assert partsym.icp.DELTA_SIM is partsym.icp.align.DELTA_SIM is constants.DELTA_SIM
    assert partsym.icp.ICP_POINTS == partsym.icp.align.ICP_POINTS == constants.ICP_POINTS
    assert patches.PATCH_POINTS == constants.PATCH_POINTS


@pytest.mark.parametrize("overlay", CONFIGS, ids=lambda p: p.stem)
def test_overlays_load_and_round_trip(overlay):
    base = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    merged = merge_configs(base, yaml.safe_load(overlay.read_text()))
    config = load_config(REPO / "config" / "config.yaml", overlay)
    assert config.to_dict() == with_defaults(merged)
    assert config.run == merged["run"] != "default"


def test_sections_are_typed_and_frozen():
    config = Config.from_dict({"annotate": {"delta_sym": {"Chair": 0.01}}, "icp": {"patches": 8}})
    assert config.icp.patches == 8 and config.patches.sizes == (512, 1024, 2048)
    assert config.annotate.delta_sym["Chair"] == 0.01
    assert config.train.symcl.pairs_per_epoch == 640
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.icp.patches = 4  # type: ignore[misc]
    with pytest.raises(TypeError):
        config.annotate.delta_sym["Table"] = 0.02  # type: ignore[index]
    assert isinstance(config.to_dict()["patches"]["sizes"], list)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"sample": {"points": -1}}, "config sample.points: -1 is less than the minimum of 16"),
        ({"bogus": 1}, "'bogus' was unexpected"),
        ({"patches": {"sizes": [512]}, "views": {"counts": [4]}}, "icp.size must be one of patches.sizes"),
        ({"views": {"counts": [4]}}, "views.counts needs one entry per patches.sizes entry"),
        ({"icp": {"patches": 300}}, "icp.patches may not exceed sample.centres"),
        ({"sample": {"points": 1000}}, "patches.sizes may not exceed sample.points"),
    ],
)  # fmt: skip
def test_invalid_configs_are_refused_in_words(data, message):
    with pytest.raises(InputError, match=None) as raised:
        Config.from_dict(data)
    assert message in str(raised.value)


def test_validate_config_accepts_every_default():
    validate_config(with_defaults({}))


def test_load_config_refuses_a_file_that_is_no_mapping(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="mapping"):
        load_config(path)
    with pytest.raises(InputError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")


def test_printing_the_config(capsys):
    from partsym.config import main

    assert main([str(REPO / "config" / "paper.yaml")]) == 0
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["run"] == "paper" and printed["detect"]["delta_sim"] == constants.DELTA_SIM
