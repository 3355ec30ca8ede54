"""``partsym detect``: output files, byte-identical reruns, one-line errors with exit 2."""

from __future__ import annotations

import inspect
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
    import torch

    torch.manual_seed(0)
    # a narrow untrained encoder: the CLI's plumbing is under test, not the features
    config = EncoderConfig(edge_widths=(4, 4), k=8, fuse_width=8, head_widths=(16,), out_dim=8)
    save_encoder(PatchEncoder(config), folder / "untrained.pt", extra={"test": True})
    return folder


def test_detect_writes_all_files_reproducibly(inputs, capsys, read_png):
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
    printed = capsys.readouterr()
    summary = json.loads(printed.out.strip().splitlines()[-1])
    first, second = ((o / "symmetries.json").read_bytes() for o in outputs)
    assert first == second
    record = json.loads(first)
    assert record["format"] == "partsym.symmetries" and record["input"]["n_points"] == 2048
    assert record["model"]["kind"] == "encoder"
    # Even the untrained encoder pairs the two boxes here (measured: one symmetry of
    # two regions of ~1000 points, d_ICP 0.0037), so the per-symmetry files are written.
    symmetries = record["symmetries"]
    assert len(symmetries) >= 1 and summary["symmetries"] == len(symmetries)
    # one line for the user on stderr, and the same in the JSON
    assert summary["summary"].startswith(f"{len(symmetries)} symmetr")
    assert f"pair.obj: {summary['summary']}" in printed.err
    for out in outputs:
        cloud = trimesh.load(out / "cloud.ply", process=False)
        assert len(cloud.vertices) == 2048
        for k in range(len(symmetries)):
            assert len(trimesh.load(out / f"symmetry_{k}.ply", process=False).vertices) == 2048
            mesh = trimesh.load(out / f"symmetry_{k}_mesh.ply", process=False)
            assert len(mesh.faces) == 24  # the input's two boxes, coloured per face
        per_symmetry = sorted(p.name for p in out.glob("symmetry_*"))
        assert per_symmetry == sorted(
            f"symmetry_{k}{end}"
            for k in range(len(symmetries))
            for end in (".ply", "_mesh.ply", ".glb")
        )
        # The shaded mesh from three views, one row per symmetry: the boxes grey,
        # region 0 blue and region 1 red (measured: some 10,000 pixels each).
        preview = read_png(out / "preview.png")
        assert preview.size[0] == 3 * 300 + 250 and preview.size[1] >= 326 * min(len(symmetries), 6)
        red, green, blue = (preview.rgb[..., c].astype(int) for c in range(3))
        assert ((blue - red) > 40).sum() > 2000 and ((red - blue) > 40).sum() > 2000
    assert summary["written"] == [str(outputs[1] / name) for name in (
        "symmetries.json", "cloud.ply", "face_labels.npz",
        *(f"symmetry_{k}{end}" for k in range(len(symmetries)) for end in (".ply", "_mesh.ply", ".glb")),
        "preview.png", "index.html",
    )]  # fmt: skip
    # Per-face labels of the input mesh: each box's faces carry its region.
    with np.load(outputs[0] / "face_labels.npz", allow_pickle=False) as archive:
        labels, vertices, faces = archive["labels"], archive["vertices"], archive["faces"]
    assert labels.shape == (len(symmetries), 24)
    box = (vertices[faces].mean(axis=1)[:, 0] > 1.0).astype(int)  # the box at x = 2, in input units
    for k in range(len(symmetries)):
        region_of_box = [np.unique(labels[k][box == b]) for b in (0, 1)]
        assert all(len(r) == 1 and r[0] >= 0 for r in region_of_box), region_of_box
        assert region_of_box[0][0] != region_of_box[1][0]
    points = np.asarray(cloud.vertices)  # normalised: the boxes lie either side of x = 0
    for symmetry in symmetries:
        assert np.max(symmetry["pairwise_d_icp"]) <= record["parameters"]["delta_sim"]
        sides = {frozenset(np.sign(points[np.asarray(r), 0]).tolist()) for r in symmetry["regions"]}
        assert sides == {frozenset({1.0}), frozenset({-1.0})}, "one region on each box"


def test_a_shape_without_symmetry_says_so(tmp_path, capsys, read_png):
    from partsym.datasets.known import blob

    blob().mesh.export(tmp_path / "blob.obj")
    out = tmp_path / "out"
    args = ["-q", "detect", str(tmp_path / "blob.obj"), "-o", str(out), "--model", "descriptor"]
    assert main([*args, "--points", "8192", "--centres", "64", "--sizes", "512", "1024"]) == 0
    printed = capsys.readouterr()
    summary = json.loads(printed.out.strip().splitlines()[-1])
    assert summary["symmetries"] == 0 and summary["summary"].startswith("no symmetry found: ")
    assert "hypotheses rejected" in summary["summary"] or "no cluster" in summary["summary"]
    assert summary["summary"] in printed.err
    assert json.loads((out / "symmetries.json").read_text())["symmetries"] == []
    assert read_png(out / "preview.png").size[0] > 0 and (out / "index.html").exists()


def test_split_flag_reaches_the_detection(inputs, capsys):
    model = str(inputs / "untrained.pt")
    out = inputs / "split"
    code = main(["-q", "detect", str(inputs / "pair.obj"), "-o", str(out), "--model", model,
                 "--split", "--no-grow", *ARGS])  # fmt: skip
    assert code == 0
    record = json.loads((out / "symmetries.json").read_text())
    assert record["parameters"]["split_rejected"] is True
    assert set(record["counts"]["split"]) == {"hypotheses", "groups", "covered", "fallback"}
    from partsym.detect.detector import detection_params

    # the paper's rule by default, split only where nothing passes it
    assert detection_params()["split_rejected"] is False
    assert detection_params()["split_fallback"] is True
    out = inputs / "paper_rule"
    code = main(["-q", "detect", str(inputs / "pair.obj"), "-o", str(out), "--model", model,
                 "--paper-rule", "--no-grow", *ARGS])  # fmt: skip
    assert code == 0
    parameters = json.loads((out / "symmetries.json").read_text())["parameters"]
    assert parameters["split_rejected"] is False and parameters["split_fallback"] is False
    from partsym.detect.detector import verification_params

    with pytest.raises(ValueError, match="exclude each other"):
        verification_params(split=True, paper_rule=True)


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


def test_default_model_is_the_measured_one():
    # The default is a measured choice (constants.DEFAULT_MODEL, README's table); the
    # CLI and the Python API share it, and it resolves without any file.
    from partsym.cli import build_parser
    from partsym.constants import DEFAULT_MODEL
    from partsym.detect.detector import detect
    from partsym.detect.embedding import resolve_embedder

    args = build_parser().parse_args(["detect", "shape.obj", "-o", "out"])
    assert args.model == DEFAULT_MODEL
    assert inspect.signature(detect).parameters["model"].default == DEFAULT_MODEL
    assert resolve_embedder(DEFAULT_MODEL).name == DEFAULT_MODEL


def test_summary_says_why_nothing_was_found_and_what_may_help():
    from types import SimpleNamespace

    from partsym.detect.output import summary

    rejected = {"single region": 2, "too many regions": 0, "degenerate region": 0,
                "d_icp above delta_sim": 1}  # fmt: skip
    counts = {"clusters": 3, "hypotheses": 3, "rejected": rejected}
    paper = SimpleNamespace(symmetries=[], counts=counts,
                            params={"split_rejected": False, "split_fallback": False})  # fmt: skip
    line = summary(paper)
    assert line.startswith("no symmetry found: 3 clusters, 3 hypotheses rejected (single region 2, ")
    assert line.endswith("; --split (split_rejected) keeps the groups inside them that pass")
    # already split, or nothing rejected for its distances: no hint
    split = SimpleNamespace(symmetries=[], counts=counts, params={"split_rejected": True})
    assert "--split" not in summary(split)
    fallback = SimpleNamespace(symmetries=[], counts=counts,
                               params={"split_rejected": False, "split_fallback": True})  # fmt: skip
    assert "--split" not in summary(fallback)
    # groups the fallback split out say so
    found = SimpleNamespace(
        symmetries=[SimpleNamespace(copies=[0, 1], group=SimpleNamespace(name="reflection"))],
        counts=dict(counts, split={"fallback": True}),
        params={},
    )
    assert summary(found).startswith(
        "1 symmetry: 2 regions, reflection (split from hypotheses the paper's"
    )
    # likenesses: marked where listed last, counted where left out
    board = SimpleNamespace(copies=[0, 1], group=SimpleNamespace(name="translation"),
                            likeness=True)  # fmt: skip
    legs = SimpleNamespace(copies=[0, 1, 2, 3], group=SimpleNamespace(name="dihedral D2"),
                           likeness=False)  # fmt: skip
    listed = SimpleNamespace(symmetries=[legs, board], counts={"likenesses": 1},
                             params={"likenesses": "last"})  # fmt: skip
    assert summary(listed) == (
        "2 symmetries: 4 regions, dihedral D2; 2 regions, translation (likeness)"
    )
    dropped = SimpleNamespace(symmetries=[], counts=dict(counts, likenesses=2),
                              params={"likenesses": "drop"})  # fmt: skip
    assert summary(dropped).startswith("no symmetry found: 2 likenesses left out (copies that")
    assert "--paper-rule" in summary(found)
    single = dict(counts, rejected=dict(rejected, **{"d_icp above delta_sim": 0}))
    alone = SimpleNamespace(symmetries=[], counts=single, params={"split_rejected": False})
    assert summary(alone) == "no symmetry found: 3 clusters, 3 hypotheses rejected (single region 2)"
    nothing = SimpleNamespace(symmetries=[], counts={"clusters": 0}, params={})
    assert "HDBSCAN found no cluster" in summary(nothing)
