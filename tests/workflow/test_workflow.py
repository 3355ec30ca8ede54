"""The Snakemake workflow: lint, formatting, dry runs, and tiny real runs."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
SNAKEFMT = Path(sys.executable).parent / "snakefmt"

pytestmark = pytest.mark.skipif(not SNAKEMAKE.exists(), reason="snakemake not installed beside python")


def snakemake(workdir: Path, *args: str, config: dict | None = None, check: bool = True):
    command = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "-d", str(workdir), "--cores", "2", *args]
    if config is not None:
        overlay = workdir / "overlay.yaml"
        workdir.mkdir(parents=True, exist_ok=True)
        overlay.write_text(yaml.safe_dump(config))
        command += ["--configfile", str(overlay)]
    result = subprocess.run(command, capture_output=True, text=True, cwd=workdir if workdir.exists() else None)
    if check and result.returncode != 0:
        raise AssertionError(f"snakemake failed ({result.returncode}):\n{result.stdout[-3000:]}\n{result.stderr[-5000:]}")
    return result


def planned_jobs(dry_run_output: str) -> dict[str, int]:
    """Rule -> job count from the 'Job stats' table of a dry run."""
    table = dry_run_output.split("Job stats:")[1].split("\n\n")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M)}


TINY = {
    "run": "tiny",
    "dataset": {"kind": "synthetic", "categories": ["Chair", "Table"], "per_category": 2, "seed": 3},
    "sample": {"points": 2048, "centres": 32},
    "patches": {"sizes": [128, 256], "points_per_patch": 64},
    "views": {"counts": [4, 2]},
    "icp": {"patches": 6, "size": 256},
}


def test_lint_and_format_clean():
    lint = subprocess.run([str(SNAKEMAKE), "--lint"], capture_output=True, text=True, cwd=REPO)
    assert lint.returncode == 0 and "Congratulations" in lint.stdout + lint.stderr, lint.stdout + lint.stderr
    fmt = subprocess.run([str(SNAKEFMT), "--check", "."], capture_output=True, text=True, cwd=REPO)
    assert fmt.returncode == 0, fmt.stdout + fmt.stderr


def test_default_config_dry_run(tmp_path):
    result = snakemake(tmp_path, "-n", "results/clouds_chair.csv")
    assert "sample" in result.stdout and "dataset" in result.stdout


def test_invalid_config_is_rejected(tmp_path):
    result = snakemake(tmp_path, "-n", "results/x/clouds_chair.csv", config={"run": "x", "sample": {"points": -1}},
                       check=False)
    assert result.returncode != 0 and "points" in result.stdout + result.stderr
    mismatch = {"run": "x", "patches": {"sizes": [512]}, "views": {"counts": [4]}}
    result = snakemake(tmp_path, "-n", "results/x/clouds_chair.csv", config=mismatch, check=False)
    assert result.returncode != 0 and "icp.size must be one of patches.sizes" in result.stdout + result.stderr


def test_tiny_synthetic_run_caches_and_reuses(tmp_path):
    snakemake(tmp_path, "results/tiny/clouds_chair.csv", "results/tiny/clouds_table.csv", config=TINY)
    table = pd.read_csv(tmp_path / "results/tiny/clouds_chair.csv")
    assert len(table) == 2 and (table["status"] == "ok").all() and (table["points"] == 2048).all()
    assert (table["parts"] > 1).all()
    clouds = sorted((tmp_path / "results/cache/sample").glob("*/*.npz"))
    assert len(clouds) == 4
    stamps = {p: p.stat().st_mtime_ns for p in clouds}
    # A second run has nothing to do.
    again = snakemake(tmp_path, "-n", "results/tiny/clouds_chair.csv", config=TINY)
    assert "Nothing to be done" in again.stdout + again.stderr
    # An overlay that changes only the run name reuses every cached artefact.
    renamed = dict(TINY, run="tiny_renamed")
    snakemake(tmp_path, "results/tiny_renamed/clouds_chair.csv", config=renamed)
    assert {p: p.stat().st_mtime_ns for p in clouds} == stamps
    assert (tmp_path / "results/tiny_renamed/clouds_chair.csv").exists()
    # Changing the sample size writes new clouds under a new key, beside the old ones.
    bigger = dict(TINY, sample={"points": 1024, "centres": 16})
    snakemake(tmp_path, "results/tiny/clouds_chair.csv", "--forcerun", "clouds_table", config=bigger)
    assert len(list((tmp_path / "results/cache/sample").glob("*/*.npz"))) == 4 + 2
    assert {p: p.stat().st_mtime_ns for p in clouds} == stamps


def test_tiny_patch_stage(tmp_path):
    snakemake(tmp_path, "results/tiny/patches_chair.csv", config=TINY)
    table = pd.read_csv(tmp_path / "results/tiny/patches_chair.csv")
    assert (table["status"] == "ok").all() and (table["patches"] == 32 * 2).all()
    train = table["split"] == "train"
    assert (table.loc[train, "view_pairs"] == 6).all() and (table.loc[~train, "view_pairs"] == 0).all()
    from partsym.io.artefacts import read_patch_store

    store = read_patch_store(next((tmp_path / "results/cache/patches").glob("*/*.zarr")))
    assert store.sizes == (128, 256) and store.index[256].shape == (32, 64)
    # Euclidean patches (the ablation) reuse the clouds and write beside the geodesic ones.
    euclid = dict(TINY, run="euclid", patches=dict(TINY["patches"], method="euclidean"))
    result = snakemake(tmp_path, "-n", "results/euclid/patches_chair.csv", config=euclid)
    planned = planned_jobs(result.stdout)
    assert planned.get("patches") == 2 and "sample" not in planned and "dataset" not in planned


def test_tiny_annotate_stage(tmp_path):
    config = dict(TINY, annotate={"points_per_part": 128}, icp=dict(TINY["icp"], restarts=8))
    snakemake(tmp_path, "results/tiny/annotate_chair.csv", config=config)
    table = pd.read_csv(tmp_path / "results/tiny/annotate_chair.csv")
    assert (table["status"] == "ok").all() and len(table) == 2
    assert table["delta_sym"].nunique() == 1 and (table["constructed_groups"] > 0).all()
    assert table["precision"].between(0, 1).all() and table["recall"].between(0, 1).all()
    # The threshold was calibrated on train+val shapes only.
    (choice,) = (tmp_path / "results/cache/gt").glob("*/delta/chair.json")
    calibrated = json.loads(choice.read_text())
    assert calibrated["source"] == "calibrated"
    assert calibrated["shapes"] == int((table["split"] != "test").sum())
    # A given threshold replaces calibration and needs no calibration shapes.
    given = dict(config, run="given", annotate=dict(config["annotate"], delta_sym={"Chair": 0.01}))
    result = snakemake(tmp_path, "-n", "results/given/annotate_chair.csv", config=given)
    planned = planned_jobs(result.stdout)
    assert "parts" not in planned and planned["gt"] == 2


def test_partnet_needs_given_delta_sym(tmp_path):
    config = {"run": "pn", "dataset": {"kind": "partnet", "root": str(tmp_path), "categories": ["Chair"]}}
    result = snakemake(tmp_path, "-n", "results/pn/clouds_chair.csv", config=config, check=False)
    assert result.returncode != 0 and "annotate.delta_sym must be given" in result.stdout + result.stderr


def test_bad_shape_is_recorded_and_skipped(tmp_path):
    sys.path.insert(0, str(REPO / "tests" / "io"))
    from test_partnet import write_minimal_partnet

    root = tmp_path / "partnet"
    write_minimal_partnet(root)
    good = root / "data_v0" / "1234"
    broken = root / "data_v0" / "5678"
    shutil.copytree(good, broken)
    (broken / "objs" / "new-2.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    split = root / "stats" / "train_val_test_split" / "Chair.test.json"
    split.write_text(json.dumps([{"anno_id": "1234", "model_id": "a"}, {"anno_id": "5678", "model_id": "b"},
                                 {"anno_id": "9999", "model_id": "missing"}]))
    config = {"run": "pn", "dataset": {"kind": "partnet", "root": str(root), "categories": ["Chair"]},
              "sample": {"points": 1024, "centres": 8},
              "patches": {"sizes": [128], "points_per_patch": 32}, "views": {"counts": [4]},
              "icp": {"patches": 4, "size": 128, "restarts": 8}, "annotate": {"delta_sym": {"Chair": 0.005},
              "points_per_part": 64}}
    snakemake(tmp_path / "work", "results/pn/clouds_chair.csv", "results/pn/patches_chair.csv",
              "results/pn/annotate_chair.csv", config=config)
    annotated = pd.read_csv(tmp_path / "work/results/pn/annotate_chair.csv").set_index("sid")
    assert annotated.loc[1234, "status"] == "ok" and annotated.loc[1234, "delta_sym"] == 0.005
    assert annotated.loc[5678, "status"] == "failed" and "new-2.obj" in annotated.loc[5678, "message"]
    patches = pd.read_csv(tmp_path / "work/results/pn/patches_chair.csv").set_index("sid")
    assert patches.loc[1234, "status"] == "ok" and patches.loc[1234, "patches"] == 8
    assert patches.loc[5678, "status"] == "failed" and "new-2.obj" in patches.loc[5678, "message"]
    table = pd.read_csv(tmp_path / "work/results/pn/clouds_chair.csv").set_index("sid")
    assert table.loc[1234, "status"] == "ok"
    assert table.loc[5678, "status"] == "failed" and "new-2.obj" in table.loc[5678, "message"]
    assert table.loc[9999, "status"] == "failed" and "data_v0/9999: no such file" in table.loc[9999, "message"]


END_TO_END = dict(
    TINY,
    run="e2e",
    dataset=dict(TINY["dataset"], per_category=3),
    icp=dict(TINY["icp"], restarts=8),
    annotate={"points_per_part": 128},
    train={
        "symcl": {"epochs": 1, "batch_size": 8},
        "symml": {"epochs": 1, "batch_patches": 4, "batches_per_shape": 1},
    },
    detect={"grow_steps": 10},
    bench={"oracle_shapes": 1, "oracle_patches": 8, "render_shapes": 1},
)


def test_tiny_end_to_end_benchmark(tmp_path):
    """The main job's whole DAG on a tiny config: dataset to report."""
    snakemake(tmp_path, "results/e2e/report.md", config=END_TO_END)
    models = ["symcl", "symml", "untrained", "descriptor", "oracle"]
    for bench in ("pspsb", "psb"):
        table = pd.read_csv(tmp_path / f"results/e2e/{bench}_chair.csv")
        assert list(table["model"]) == models
        assert {"ICP", "IoU", "COV", "#Models", "gt_icp", "n_shapes_with_gt"} <= set(table.columns)
        for column in ("IoU", "COV"):
            values = table[column].dropna()
            assert ((values >= 0) & (values <= 1)).all(), (bench, column)
        assert (table["ICP"].dropna() >= 0).all()
        assert (table["#Models"] <= table["n_shapes"]).all()
        per_shape = pd.read_parquet(tmp_path / f"results/e2e/{bench}_chair.parquet")
        assert set(per_shape["model"]) == set(models)
    pspsb = pd.read_csv(tmp_path / "results/e2e/pspsb_chair.csv")
    assert pspsb["threshold"].notna().all()
    report = (tmp_path / "results/e2e/report.md").read_text()
    assert "PSPSB" in report and "PSB" in report and "symml" in report
    assert (tmp_path / "results/e2e/report.html").stat().st_size > 1000
    # Every stage's artefacts are cached: a second request has nothing to do.
    again = snakemake(tmp_path, "-n", "results/e2e/report.md", config=END_TO_END)
    assert "Nothing to be done" in again.stdout + again.stderr
