"""Killing the workflow during the ICP precomputation and resuming it."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
import zarr

from partsym.io.artefacts import icp_patch_clouds, read_icp_store

N_PATCHES = 20
TARGET = "results/resume/icp_chair.csv"


@pytest.fixture
def resume_config(tiny_config):
    """The tiny config on 3 chairs: one test, two train (one ICP batch job of two shapes).
    The literal ICP method is the slow one: it leaves time to kill the run part-way."""
    return dict(
        tiny_config,
        run="resume",
        dataset=dict(tiny_config["dataset"], categories=["Chair"], per_category=3),
        icp={"patches": N_PATCHES, "size": 256, "row_block": 1, "method": "literal"},
    )


@pytest.fixture
def command(snakemake_command):
    """argv of a workflow run in ``workdir`` with its ``overlay.yaml``."""

    def build(workdir: Path, *args: str) -> list[str]:
        return snakemake_command(workdir, *args, configfile=workdir / "overlay.yaml")

    return build


def done_rows(partial: Path) -> int:
    try:
        return int(zarr.open_group(str(partial), mode="r")["done"][...].sum())
    except Exception:  # not there yet, or being written
        return 0


@pytest.mark.slow
def test_killed_icp_run_resumes_without_recomputing(tmp_path, command, resume_config):
    """Two training chairs share one ICP batch job; it is killed inside the second
    shape's matrix. The rerun reuses the first shape (batch journal) and the second's
    finished rows (partial store), and ends with the uninterrupted matrices."""
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(resume_config))
    process = subprocess.Popen(command(tmp_path, TARGET), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    icp_dir = tmp_path / "results/cache/icp"
    partial = None
    deadline = time.monotonic() + 400
    try:
        while time.monotonic() < deadline and process.poll() is None:
            second = list(icp_dir.glob("*/chair_0002.partial.zarr"))
            if list(icp_dir.glob("*/chair_0001.zarr")) and second \
                    and 3 <= done_rows(second[0]) <= N_PATCHES - 6:
                partial = second[0]
                break
            time.sleep(0.05)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert partial is not None, "the run finished or stalled before it could be killed part-way"
    killed_at = done_rows(partial)
    first_store = partial.with_name("chair_0001.zarr")
    first_matrix, _, _ = read_icp_store(first_store)
    final_store = partial.with_name("chair_0002.zarr")
    assert not final_store.exists()
    journal = next(icp_dir.glob("*/batches/chair-train-000.progress.jsonl"))

    subprocess.run(command(tmp_path, "--unlock"), check=True, capture_output=True)
    rerun = subprocess.run(command(tmp_path, TARGET, "--rerun-incomplete"), capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    log = next((tmp_path / "results/logs/icp").glob("*/chair-train-000.log")).read_text()
    assert "batch chair-train-000: resumed, 1 of 2 shapes reused" in log
    assert "chair_0001" not in log.split("resumed, 1 of 2 shapes reused")[1].split("rows reused")[0]
    reused = int(re.search(rf"(\d+) of {N_PATCHES} rows reused", log).group(1))
    assert reused >= killed_at  # every row marked done before the kill was kept
    assert not partial.exists() and not journal.exists()

    np.testing.assert_array_equal(read_icp_store(first_store)[0], first_matrix)
    matrix, _, params = read_icp_store(final_store)
    assert params["reused_rows"] == reused
    # The same matrices as an uninterrupted computation.
    from partsym.icp.align import icp_distance_matrix

    for sid, result in (("chair_0001", first_matrix), ("chair_0002", matrix)):
        cloud = next((tmp_path / "results/cache/sample").glob(f"*/{sid}.npz"))
        patches = next((tmp_path / "results/cache/patches").glob(f"*/{sid}.zarr"))
        clouds, _ = icp_patch_clouds(cloud, patches, N_PATCHES, 256)
        reference = icp_distance_matrix(clouds, method="literal", seed=0, n_jobs=2)
        np.testing.assert_array_equal(result, reference)


@pytest.mark.slow
def test_corrupt_icp_store_is_detected_and_rebuilt(tmp_path, command, resume_config):
    config = dict(resume_config, run="corrupt", dataset=dict(resume_config["dataset"], per_category=2),
                  icp=dict(resume_config["icp"], patches=6, method="fast", row_block=3))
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


@pytest.mark.slow
def test_killed_training_resumes_from_its_checkpoint(tmp_path, command, resume_config):
    import shutil

    import torch

    train_config = dict(
        resume_config,
        run="train_resume",
        patches={"sizes": [128, 256], "points_per_patch": 128},
        views={"counts": [16, 8]},
        icp={"patches": 4, "size": 256, "restarts": 4},
        # Epochs of a few seconds each: enough to kill it after its second checkpoint.
        train={"checkpoint_every": 1, "symcl": {"epochs": 8, "batch_size": 8}},
    )
    (tmp_path / "overlay.yaml").write_text(yaml.safe_dump(train_config))
    target = "train_symcl"
    process = subprocess.Popen(command(tmp_path, target), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    checkpoints = []
    deadline = time.monotonic() + 400
    try:
        while time.monotonic() < deadline and process.poll() is None:
            checkpoints = sorted((tmp_path / "results/cache/models/symcl").glob("*/checkpoints/epoch-*.pt"))
            if checkpoints and int(checkpoints[-1].stem.split("-")[1]) >= 2:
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
