"""The failure policy of workflow jobs (partsym.workflow.runner.run_job, run_batch).

A shape's own failures (unusable input: InputError; a failed upstream artefact:
ShapeFailed) are recorded at its output and the batch goes on; anything else is a
bug: it is logged with its traceback and fails the job, and so the workflow.
"""

from __future__ import annotations

import logging
import os
import subprocess
from functools import partial
from pathlib import Path

import pytest
import yaml

from partsym.errors import InputError
from partsym.io.store import ShapeFailed
from partsym.workflow.batches import BatchTask, journal_path, run_batch
from partsym.workflow.runner import run_job


class Recorder:
    """A ``record_failure`` that remembers what it was asked to write."""

    def __init__(self):
        self.records: dict[str, str] = {}

    def __call__(self, output, message: str) -> None:
        self.records[str(output)] = message


def raising(error: BaseException):
    def work() -> None:
        raise error

    return work


def test_unusable_input_is_recorded(tmp_path):
    record = Recorder()
    output = tmp_path / "shape.npz"
    work = raising(InputError("chair.obj", "mesh has zero surface area"))
    assert run_job(output, "chair.obj", work, record_failure=record) is False
    assert record.records == {str(output): "chair.obj: mesh has zero surface area"}


def test_an_upstream_failure_is_passed_on(tmp_path):
    record = Recorder()
    output = tmp_path / "shape.zarr"
    work = raising(ShapeFailed(tmp_path / "cloud.npz", "chair.obj: no faces"))
    assert run_job(output, "cloud.npz", work, record_failure=record) is False
    assert record.records == {str(output): "chair.obj: no faces"}


def test_a_programming_error_fails_the_job_with_its_traceback(tmp_path, caplog):
    record = Recorder()
    with caplog.at_level(logging.ERROR, logger="partsym"), pytest.raises(TypeError, match="bug"):
        run_job(tmp_path / "shape.npz", "cloud.npz", raising(TypeError("bug")), record_failure=record)
    assert record.records == {}  # nothing hides the bug behind a "failed shape"
    (logged,) = [r for r in caplog.records if r.exc_info]
    assert logged.exc_info[0] is TypeError and "cloud.npz" in logged.getMessage()


def test_a_stage_job_raises_on_a_programming_error(tmp_path, box_obj, monkeypatch):
    """A stage function that raises TypeError (a bug) inside the sample job."""
    import partsym.geometry.cloud
    from partsym.workflow.data_jobs import sample_job

    def broken(*args, **kwargs):
        raise TypeError("sample_shape() got an unexpected keyword argument")

    monkeypatch.setattr(partsym.geometry.cloud, "sample_shape", broken)
    output = tmp_path / "cloud.npz"
    with pytest.raises(TypeError, match="unexpected keyword"):
        sample_job(box_obj, output, points=256, centres=8, seed=0)
    assert not output.exists()


def write_or_raise(output: str, error: str | None) -> bool:
    """A stand-in shape job (module level: picklable for worker processes)."""
    if error == "input":
        return run_job(output, output, raising(InputError(output, "unreadable")),
                       record_failure=lambda out, msg: Path(out).write_text("failed: " + msg))  # fmt: skip
    if error == "bug":
        return run_job(output, output, raising(KeyError("bug")))
    Path(output).write_text("ok")
    return True


@pytest.mark.parametrize("workers", [1, 2])
def test_a_batch_records_shape_failures_and_fails_on_a_bug(tmp_path, workers):
    def tasks(errors):
        return [
            BatchTask(sid, str(tmp_path / f"{sid}.txt"),
                      partial(write_or_raise, str(tmp_path / f"{sid}.txt"), error))
            for sid, error in errors.items()
        ]  # fmt: skip

    manifest = tmp_path / "batches" / "chair-train-000.json"
    record = run_batch(manifest, tasks({"a": None, "b": "input"}), workers=workers, progress=False)
    assert record["failed"] == 1 and (tmp_path / "b.txt").read_text().startswith("failed: ")

    manifest = tmp_path / "batches" / "chair-train-001.json"
    with pytest.raises(KeyError, match="bug"):
        run_batch(manifest, tasks({"c": None, "d": "bug"}), workers=workers, progress=False)
    assert not manifest.exists()  # the job failed: no manifest, so Snakemake reruns it
    assert not (tmp_path / "d.txt").exists()
    if workers == 1:  # in order: the shape before the bug is journaled for the rerun
        assert '"sid": "c"' in journal_path(manifest).read_text()


# ------------------------------------------------------------------- workflow
#: Imported by every Python process started with it on PYTHONPATH; breaks the
#: sample stage's sample_shape in the sample jobs' scripts only.
INJECT = '''
import sys

if sys.argv and sys.argv[0].endswith(".sample.py"):
    import partsym.geometry.cloud

    def broken(*args, **kwargs):
        raise TypeError("injected programming error")

    partsym.geometry.cloud.sample_shape = broken
'''


def test_a_programming_error_fails_the_workflow(tmp_path, snakemake_command, tiny_config):
    """A TypeError injected into the sample jobs' scripts fails the run (~20 s)."""
    inject = tmp_path / "inject"
    inject.mkdir()
    (inject / "sitecustomize.py").write_text(INJECT)
    work = tmp_path / "work"
    work.mkdir()
    overlay = work / "overlay.yaml"
    config = dict(tiny_config, dataset=dict(tiny_config["dataset"], categories=["Chair"]))
    overlay.write_text(yaml.safe_dump(config))
    command = snakemake_command(work, "results/tiny/clouds_chair.csv", configfile=overlay)
    env = {**os.environ, "PYTHONPATH": str(inject)}
    result = subprocess.run(command, capture_output=True, text=True, cwd=work, env=env)
    assert result.returncode != 0, result.stdout[-3000:]
    assert not (work / "results/tiny/clouds_chair.csv").exists()
    logs = list((work / "results/logs/sample").glob("*/*.log"))
    text = "".join(p.read_text() for p in logs)
    assert "Traceback" in text and "TypeError: injected programming error" in text, text[-3000:]
    # No shape was recorded as failed: the bug did not become a "failed shape".
    assert not list((work / "results/cache/sample").glob("*/*.npz"))
