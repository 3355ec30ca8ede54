"""Batch jobs: planning, manifests, and resuming an interrupted batch."""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path

import pytest

from partsym.errors import InputError
from partsym.workflow.batches import BatchTask, journal_path, plan_batches, read_manifest, run_batch


def write_shape(output: str, sid: str, log: str | None = None, fail: bool = False) -> bool:
    """A stand-in stage: writes its artefact and notes each call in ``log``."""
    if log is not None:
        with open(log, "a") as handle:
            handle.write(sid + "\n")
    Path(output).write_text("failed" if fail else sid)
    return not fail


class Interrupted(BaseException):
    """Stands in for a kill: not an Exception, so nothing on the way catches it."""


def interrupt(output: str) -> bool:
    raise Interrupted(output)


def tasks_for(folder: Path, sids, log: Path | None = None, fail=()):
    return [
        BatchTask(sid, str(folder / f"{sid}.txt"),
                  partial(write_shape, str(folder / f"{sid}.txt"), sid,
                          str(log) if log else None, sid in fail))
        for sid in sids
    ]  # fmt: skip


def calls(log: Path) -> list[str]:
    return log.read_text().split() if log.exists() else []


def test_plan_groups_by_category_and_split_in_order():
    shapes = [(f"c{i}", "chair", "train") for i in range(5)] + [("t0", "table", "train"),
              ("c9", "chair", "test")]  # fmt: skip
    batches = plan_batches(shapes, 2)
    assert batches == {
        "chair-train-000": ("c0", "c1"),
        "chair-train-001": ("c2", "c3"),
        "chair-train-002": ("c4",),
        "table-train-000": ("t0",),
        "chair-test-000": ("c9",),
    }
    # More shapes at the end of a group change only its last batch.
    grown = plan_batches(shapes[:5] + [("c5", "chair", "train")] + shapes[5:], 2)
    assert {k: v for k, v in grown.items() if k != "chair-train-002"} == {
        k: v for k, v in batches.items() if k != "chair-train-002"
    }
    assert grown["chair-train-002"] == ("c4", "c5")
    assert plan_batches(shapes, 100)["chair-train-000"] == tuple(f"c{i}" for i in range(5))
    with pytest.raises(InputError, match="shapes_per_job"):
        plan_batches(shapes, 0)


def test_run_batch_writes_every_shape_and_a_manifest(tmp_path):
    manifest = tmp_path / "batches" / "chair-train-000.json"
    record = run_batch(manifest, tasks_for(tmp_path, ["a", "b", "c"], fail={"b"}), progress=False)
    assert [s["sid"] for s in record["shapes"]] == ["a", "b", "c"]
    assert [s["ok"] for s in record["shapes"]] == [True, False, True]
    assert record["failed"] == 1 and record["reused"] == 0 and record["batch"] == "chair-train-000"
    assert (tmp_path / "a.txt").read_text() == "a" and (tmp_path / "b.txt").read_text() == "failed"
    assert not journal_path(manifest).exists()
    assert read_manifest(manifest)["b"] == {"output": str(tmp_path / "b.txt"), "ok": False}


def test_interrupted_batch_resumes_from_its_journal(tmp_path):
    manifest = tmp_path / "batches" / "chair-train-000.json"
    log = tmp_path / "calls.log"
    tasks = tasks_for(tmp_path, ["a", "b", "c", "d"], log)
    # Killed while working on "c": "a" and "b" are in the journal, no manifest.
    killed = tasks[:2] + [BatchTask("c", tasks[2].output, partial(interrupt, tasks[2].output))] + tasks[3:]
    with pytest.raises(Interrupted):
        run_batch(manifest, killed, progress=False)
    assert not manifest.exists()
    assert [json.loads(line)["sid"] for line in journal_path(manifest).read_text().splitlines()] == ["a", "b"]
    # A line cut off by the kill does not count.
    with open(journal_path(manifest), "a") as journal:
        journal.write('{"sid": "c", "out')
    record = run_batch(manifest, tasks, progress=False)
    assert calls(log) == ["a", "b", "c", "d"]  # a and b ran once, before the kill
    assert record["reused"] == 2
    assert not journal_path(manifest).exists()


def test_journal_entry_without_its_artefact_is_recomputed(tmp_path):
    manifest = tmp_path / "batches" / "x-train-000.json"
    log = tmp_path / "calls.log"
    tasks = tasks_for(tmp_path, ["a", "b"], log)
    journal = journal_path(manifest)
    journal.parent.mkdir(parents=True)
    journal.write_text(
        json.dumps({"sid": "a", "output": tasks[0].output, "ok": True}) + "\n"
        + json.dumps({"sid": "b", "output": tasks[1].output, "ok": True}) + "\n"
    )
    tasks[0].run()  # only a's artefact is on disk
    log.unlink()
    record = run_batch(manifest, tasks, progress=False)
    assert calls(log) == ["b"] and record["reused"] == 1


def test_fresh_start_recomputes_existing_artefacts(tmp_path):
    """No journal (first run, --forcerun, changed params): every shape is computed."""
    manifest = tmp_path / "batches" / "x-train-000.json"
    log = tmp_path / "calls.log"
    tasks = tasks_for(tmp_path, ["a", "b"], log)
    run_batch(manifest, tasks, progress=False)
    manifest.unlink()
    run_batch(manifest, tasks, progress=False)
    assert calls(log) == ["a", "b", "a", "b"]


def test_workers_give_the_same_manifest(tmp_path):
    serial = run_batch(tmp_path / "s" / "b.json", tasks_for(tmp_path, "abcde", fail={"c"}), progress=False)
    parallel = run_batch(tmp_path / "p" / "b.json", tasks_for(tmp_path, "abcde", fail={"c"}),
                         workers=2, progress=False)  # fmt: skip
    assert serial["shapes"] == parallel["shapes"]
    assert (tmp_path / "s" / "b.json").read_bytes() == (tmp_path / "p" / "b.json").read_bytes()


def test_bad_batches_are_refused(tmp_path):
    with pytest.raises(InputError, match="twice"):
        run_batch(tmp_path / "b.json", tasks_for(tmp_path, ["a", "a"]), progress=False)
    with pytest.raises(InputError, match="missing"):
        read_manifest(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(InputError, match="not a batch manifest"):
        read_manifest(tmp_path / "bad.json")
