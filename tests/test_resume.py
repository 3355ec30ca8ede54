"""Killing the workflow during the ICP precomputation and resuming it."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
import zarr

from partsym.pipeline import icp_patch_clouds, read_icp_store

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = REPO / ".venv" / "bin" / "snakemake"
if not SNAKEMAKE.exists():
    import shutil

    SNAKEMAKE = Path(shutil.which("snakemake") or "snakemake")

N_PATCHES = 20
CONFIG = {
    "run": "resume",
    "dataset": {"kind": "synthetic", "categories": ["Chair"], "per_category": 2, "seed": 3},
    "sample": {"points": 2048, "centres": 32},
    "patches": {"sizes": [128, 256], "points_per_patch": 64},
    "views": {"counts": [4, 2]},
    # The literal method is the slow one: it leaves time to kill the run part-way.
    "icp": {"patches": N_PATCHES, "size": 256, "row_block": 1, "method": "literal"},
}
TARGET = "results/resume/icp_chair.csv"


def command(workdir: Path, *args: str) -> list[str]:
    # --configfile takes several values: it must come after the targets.
    return [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "-d", str(workdir), "--cores", "2",
            *args, "--configfile", str(workdir / "overlay.yaml")]


def done_rows(partial: Path) -> int:
    try:
        return int(zarr.open_group(str(partial), mode="r")["done"][...].sum())
    except Exception:  # not there yet, or being written
        return 0


@pytest.mark.slow
def test_killed_icp_run_resumes_without_recomputing(tmp_path):
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(CONFIG))
    process = subprocess.Popen(command(tmp_path, TARGET), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    partial = None
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and process.poll() is None:
            found = list((tmp_path / "results/cache/icp").glob("*/*.partial.zarr"))
            if found and 3 <= done_rows(found[0]) <= N_PATCHES - 6:
                partial = found[0]
                break
            time.sleep(0.05)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert partial is not None, "the run finished or stalled before it could be killed part-way"
    killed_at = done_rows(partial)
    final_store = Path(str(partial).replace(".partial.zarr", ".zarr"))
    assert not final_store.exists()

    subprocess.run(command(tmp_path, "--unlock"), check=True, capture_output=True)
    rerun = subprocess.run(command(tmp_path, TARGET, "--rerun-incomplete"), capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    log = next((tmp_path / "results/logs/icp").glob("*/*.log")).read_text()
    reused = int(log.split(" of ")[0].rsplit(" ", 1)[-1])
    assert reused >= killed_at  # every row marked done before the kill was kept
    assert f"{reused} of {N_PATCHES} rows reused" in log
    assert not partial.exists()

    matrix, _, params = read_icp_store(final_store)
    assert params["reused_rows"] == reused
    # The same matrix as an uninterrupted computation.
    from partsym.icp import icp_distance_matrix

    cloud = next((tmp_path / "results/cache/sample").glob("*/*.npz"))
    patches = next((tmp_path / "results/cache/patches").glob(f"*/{cloud.stem}.zarr"))
    clouds, _ = icp_patch_clouds(cloud, patches, N_PATCHES, 256)
    reference = icp_distance_matrix(clouds, method="literal", seed=0, n_jobs=2)
    np.testing.assert_array_equal(matrix, reference)


def test_corrupt_icp_store_is_detected_and_rebuilt(tmp_path):
    config = dict(CONFIG, run="corrupt", icp=dict(CONFIG["icp"], patches=6, method="fast", row_block=3))
    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(config))
    target = "results/corrupt/icp_chair.csv"
    subprocess.run(command(tmp_path, target), check=True, capture_output=True)
    store = next((tmp_path / "results/cache/icp").glob("*/*.zarr"))
    good, _, _ = read_icp_store(store)
    group = zarr.open_group(str(store), mode="r+")
    group["matrix"][0, 1] = 0.123
    from partsym.errors import InputError

    with pytest.raises(InputError, match="digest"):
        read_icp_store(store)
    # The status table reports it rather than using it.
    subprocess.run(command(tmp_path, target, "--forcerun", "icp_table"), check=True, capture_output=True)
    import pandas as pd

    table = pd.read_csv(tmp_path / target)
    assert (table["status"] == "failed").all() and table["message"].str.contains("digest").all()
    # Forcing the stage rebuilds it.
    subprocess.run(command(tmp_path, target, "--forcerun", "icp"), check=True, capture_output=True)
    rebuilt, _, _ = read_icp_store(store)
    np.testing.assert_array_equal(rebuilt, good)


TRAIN_CONFIG = dict(
    CONFIG,
    run="train_resume",
    dataset=dict(CONFIG["dataset"], per_category=3),
    patches={"sizes": [128, 256], "points_per_patch": 128},
    views={"counts": [16, 8]},
    icp={"patches": 4, "size": 256, "restarts": 4},
    train={"checkpoint_every": 1, "symcl": {"epochs": 30, "batch_size": 8}},
)


@pytest.mark.slow
def test_killed_training_resumes_from_its_checkpoint(tmp_path):
    import shutil

    import torch

    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(TRAIN_CONFIG))
    target = "train_symcl"
    process = subprocess.Popen(command(tmp_path, target), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    checkpoints = []
    deadline = time.monotonic() + 400
    try:
        while time.monotonic() < deadline and process.poll() is None:
            checkpoints = sorted((tmp_path / "results/cache/models/symcl").glob("*/checkpoints/epoch-*.pt"))
            if checkpoints and int(checkpoints[-1].stem.split("-")[1]) >= 3:
                break
            time.sleep(0.05)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert checkpoints, "training finished or stalled before it could be killed part-way"
    model_dir = checkpoints[-1].parents[1]
    assert not (model_dir / "encoder.pt").exists()

    subprocess.run(command(tmp_path, "--unlock"), check=True, capture_output=True)
    rerun = subprocess.run(command(tmp_path, target, "--rerun-incomplete"), capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    log = next((tmp_path / "results/logs/train/symcl").glob("*.log")).read_text()
    assert "resuming from" in log and "training from the start" not in log
    resumed = torch.load(model_dir / "encoder.pt", map_location="cpu", weights_only=True)
    shutil.copy(model_dir / "train_log.parquet", tmp_path / "resumed_log.parquet")

    # The same weights as an uninterrupted run: drop the checkpoints and train again.
    shutil.rmtree(model_dir / "checkpoints")
    again = subprocess.run(command(tmp_path, target, "--forcerun", target), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr[-3000:]
    fresh = torch.load(model_dir / "encoder.pt", map_location="cpu", weights_only=True)
    assert resumed["state_dict"].keys() == fresh["state_dict"].keys()
    for key, value in fresh["state_dict"].items():
        assert torch.equal(value, resumed["state_dict"][key]), key
    import pandas as pd

    resumed_log = pd.read_parquet(tmp_path / "resumed_log.parquet")
    fresh_log = pd.read_parquet(model_dir / "train_log.parquet")
    pd.testing.assert_frame_equal(resumed_log, fresh_log)
