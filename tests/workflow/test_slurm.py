"""The SLURM profiles, and a real one-node SLURM run of a tiny target.

The real run (tests/slurm/run_slurm_test.sh) starts munged, slurmctld and slurmd on
localhost and takes ~1.5 minutes on 2 cores (it installs slurm-wlm and munge with
apt-get when they are missing and it runs as root). It is skipped, with the
reason, when SLURM cannot be installed or its daemons cannot start, and with
PARTSYM_SLURM_TEST=0.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "tests" / "slurm" / "run_slurm_test.sh"
SLURM = REPO / "profiles" / "slurm" / "config.yaml"
SLURM_GPU = REPO / "profiles" / "slurm-gpu" / "config.yaml"
GPU_RULES = ("train_symcl", "train_symml", "embed")


def load(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def test_slurm_profiles_agree_except_for_the_gpu_lines():
    cpu, gpu = load(SLURM), load(SLURM_GPU)
    assert cpu["executor"] == gpu["executor"] == "slurm"
    for rule in GPU_RULES:
        assert gpu["set-resources"][rule].pop("gres") == "gpu:1"
        # GPU jobs get their own (shorter) limits; everything else must be the same.
        cpu["set-resources"].pop(rule), gpu["set-resources"].pop(rule)
        cpu["set-threads"].pop(rule), gpu["set-threads"].pop(rule)
    assert cpu == gpu


def test_slurm_profile_dry_run_plans_batch_jobs(tmp_path, snakemake_command, planned_jobs, tiny_config):
    """The profile parses (resources, threads) and plans the tiny target, a job per batch."""
    pytest.importorskip("snakemake_executor_plugin_slurm")
    overlay = tmp_path / "overlay.yaml"
    chairs = dict(tiny_config, dataset=dict(tiny_config["dataset"], categories=["Chair"]))
    overlay.write_text(yaml.safe_dump(chairs))
    command = snakemake_command(tmp_path, "-n", "--workflow-profile", str(SLURM.parent),
                                "results/tiny/icp_chair.csv", configfile=overlay, cores=None)  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out[-3000:]
    assert "runtime=60" in out and "mem_mb=16000" in out  # the patches rule's limits
    # The ICP table needs the train shape only: one batch job per per-shape stage.
    assert planned_jobs(result.stdout) == {"dataset": 1, "sample": 1, "patches": 1, "icp": 1,
                                           "icp_table": 1, "total": 5}  # fmt: skip
    assert set(re.findall(r"wildcards: batch=([\w-]+)", result.stdout)) == {"chair-train-000"}


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("PARTSYM_SLURM_TEST") == "0",
                    reason="real SLURM test switched off (PARTSYM_SLURM_TEST=0)")
def test_tiny_target_through_a_real_slurm_cluster(snakemake_bin):
    pytest.importorskip("snakemake_executor_plugin_slurm",
                        reason="snakemake-executor-plugin-slurm missing (pip install -e '.[dev]')")
    result = subprocess.run(["bash", str(SCRIPT)], capture_output=True, text=True, cwd=REPO,
                            env=dict(os.environ, PYTHON=sys.executable, SNAKEMAKE=str(snakemake_bin)))
    if result.returncode == 77:
        pytest.skip(result.stderr.strip().splitlines()[-1])
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-6000:]
    assert "PASS" in result.stderr
