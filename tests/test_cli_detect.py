"""``partsym detect``: output files, byte-identical reruns, one-line errors with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from partsym.cli import main
from partsym.nn.encoder import EncoderConfig, PatchEncoder
from partsym.nn.weights import save_encoder

ARGS = [
    "--points",
    "2048",
    "--centres",
    "16",
    "--sizes",
    "256",
    "512",
    "--seed",
    "4",
    "--jobs",
    "1",
]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli_detect")
    first = trimesh.creation.box((0.8, 0.3, 0.2))
    second = first.copy()
    second.apply_translation((2.0, 0.0, 0.0))
    mesh = trimesh.util.concatenate([first, second])
    mesh.export(folder / "pair.obj")
    torch_seed = __import__("torch").manual_seed(0)
    assert torch_seed is not None
    # a narrow untrained encoder: the CLI's plumbing is under test, not the features
    config = EncoderConfig(edge_widths=(4, 4), k=8, fuse_width=8, head_widths=(16,), out_dim=8)
    save_encoder(PatchEncoder(config), folder / "untrained.pt", extra={"test": True})
    return folder


def test_detect_writes_all_files_reproducibly(inputs, capsys):
    model = str(inputs / "untrained.pt")
    outputs = []
    for run in ("a", "b"):
        out = inputs / run
        assert (
            main(
                ["-q", "detect", str(inputs / "pair.obj"), "-o", str(out), "--model", model, *ARGS]
            )
            == 0
        )
        outputs.append(out)
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    first, second = ((o / "symmetries.json").read_bytes() for o in outputs)
    assert first == second
    record = json.loads(first)
    assert record["format"] == "partsym.symmetries" and record["input"]["n_points"] == 2048
    assert record["model"]["kind"] == "encoder"
    for out in outputs:
        assert (out / "cloud.ply").stat().st_size > 2048 * 12
        assert (out / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        written = sorted(p.name for p in out.glob("symmetry_*.ply"))
        assert written == [f"symmetry_{k}.ply" for k in range(len(record["symmetries"]))]
    assert summary["symmetries"] == len(record["symmetries"])
    for symmetry in record["symmetries"]:
        assert np.max(symmetry["pairwise_d_icp"]) <= record["parameters"]["delta_sim"]


def test_split_flag_reaches_the_detection(inputs, capsys):
    model = str(inputs / "untrained.pt")
    out = inputs / "split"
    code = main(["-q", "detect", str(inputs / "pair.obj"), "-o", str(out), "--model", model,
                 "--split", "--no-grow", *ARGS])  # fmt: skip
    assert code == 0
    record = json.loads((out / "symmetries.json").read_text())
    assert record["parameters"]["split_rejected"] is True
    assert set(record["counts"]["split"]) == {"hypotheses", "groups", "covered"}
    from partsym.detect.detector import detection_params

    assert detection_params()["split_rejected"] is False  # the paper's rule by default


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda folder: folder / "missing.obj", "missing.obj"),
        (
            lambda folder: (folder / "empty.obj").write_text(" ") and folder / "empty.obj",
            "empty.obj",
        ),
    ],
)
def test_bad_shape_is_one_line_and_exit_2(inputs, capsys, make, needle):
    path = make(inputs)
    status = main(
        [
            "detect",
            str(path),
            "-o",
            str(inputs / "bad"),
            "--model",
            str(inputs / "untrained.pt"),
            *ARGS,
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1 and needle in err[0]


def test_missing_model_is_exit_2(inputs, capsys):
    status = main(
        [
            "-q",
            "detect",
            str(inputs / "pair.obj"),
            "-o",
            str(inputs / "nomodel"),
            "--model",
            "pretrained-nothing",
            *ARGS,
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "pretrained-nothing" in err[0]
