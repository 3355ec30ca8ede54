"""Detection end to end on one generated chair: seconds per stage.

A chair of the embedded synthetic generator (PartNet layout, written to a temporary
folder) goes through :func:`partsym.detect.detect` -- sampling, geodesic patches,
embedding, HDBSCAN, regions + ICP verification, growing -- with one shared
``GeodesicSolver`` and two workers. Two scales: the default configuration
(2^14 points, 256 centres, sizes 512/1024/2048) and the paper's (2^16 points,
2^11 centres, sizes 512..8192). Target at paper scale: <= 120 s on two cores.

The embedder is an untrained ``PatchEncoder`` (the trained ones cost the same per
patch), or ``--model descriptor`` / a ``.pt`` file.

``--known`` runs the known-answer cases instead (:mod:`partsym.datasets.known`: a
cube, a table, a gear, a U bracket, a scaled pair, a fence, a row of brackets,
OpenSCAD's example018 grid, a blob without symmetry; exact symmetries built in
code) at the chosen scale with ``--model`` (default
:data:`partsym.constants.DEFAULT_MODEL`), scores each detection against its
expected pieces (:func:`partsym.bench.known.score_detection`) and prints one row
per expected symmetry (scene018 has four): expected pieces, regions found,
per-piece IoU and coverage, pass, and seconds per stage. It exits 0 whatever passes: it measures, the CI test
(``tests/detect/test_known.py``) asserts.

``--timing`` measures what a user waits for: ``partsym detect`` end to end
(detection and every output file, the preview and viewer included) on the known
cube (3072 triangles) and a 50,000-triangle gear (``gear(cell=0.027)``) at the
default scale, each run twice in the same process: with the paper's rules
(``grow_method: paper``, no merging, no composed pairs, no selection) and with
the defaults. It prints seconds per stage, the totals and their ratio. Targets:
the cube <= 15 s, the 50k-triangle mesh <= 60 s, on two cores.

Usage::

    python benchmarks/bench_detect.py --timing [--json timing.json]
    python benchmarks/bench_detect.py --scale default
    python benchmarks/bench_detect.py --scale paper
    python benchmarks/bench_detect.py --scale both --json out.json
    python benchmarks/bench_detect.py --known --model descriptor [--case cube] [--json known.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

SCALES = {
    "default": {"n_points": 2**14, "n_centres": 256, "sizes": (512, 1024, 2048)},
    "paper": {"n_points": 2**16, "n_centres": 2**11, "sizes": (512, 1024, 2048, 4096, 8192)},
}
STAGES = ("sample", "patches", "embed", "cluster", "verify", "grow")
#: The paper's rules where partsym has its own (``--timing``'s baseline).
PAPER_RULES = {"grow_method": "paper", "merge": False, "compose_pairs": False, "select": False,
               "split_fallback": False, "hdbscan": {"max_cluster_share": 1.0}}  # fmt: skip


def chair_folder(root: Path) -> Path:
    from partsym.datasets.synthetic import generate_shape, plan, write_shape

    spec = next(s for s in plan(per_category=1, seed=0) if s.category == "Chair")
    return write_shape(generate_shape(spec), root)


def run(scale: str, model, shape_path: Path, n_jobs: int) -> dict:
    from partsym.detect.detector import detect

    started = time.perf_counter()
    detection = detect(shape_path, model=model, n_jobs=n_jobs, seed=0, **SCALES[scale])
    total = time.perf_counter() - started
    return {
        "scale": scale,
        **{k: v for k, v in SCALES[scale].items() if k != "sizes"},
        "sizes": list(SCALES[scale]["sizes"]),
        "seconds": {stage: round(detection.timings.get(stage, 0.0), 2) for stage in STAGES},
        "total_s": round(total, 2),
        "patches": int(len(detection.labels)),
        "clusters": detection.counts["clusters"],
        "hypotheses": detection.counts["hypotheses"],
        "accepted": detection.counts["accepted"],
        "rejected": detection.counts["rejected"],
    }


def run_known(scale: str, model, name: str, n_jobs: int, params: dict | None = None) -> dict:
    """Detect one known case and score it (a row of ``--known``)."""
    from partsym.bench.known import score_detection
    from partsym.datasets.known import known_case
    from partsym.detect.detector import detect

    case = known_case(name)
    started = time.perf_counter()
    detection = detect(
        case.shape, model=model, n_jobs=n_jobs, seed=0, params=params, **SCALES[scale]
    )
    total = time.perf_counter() - started
    score = score_detection(detection, case)
    return {
        "scale": scale,
        "model": detection.model.get("name"),
        **score.as_dict(),
        "seconds": {stage: round(detection.timings.get(stage, 0.0), 2) for stage in STAGES},
        "total_s": round(total, 2),
        "clusters": detection.counts["clusters"],
        "accepted": detection.counts["accepted"],
    }


def timing_shapes() -> dict:
    """The ``--timing`` inputs: the known cube and a 50,000-triangle gear."""
    from partsym.datasets.known import cube, gear

    return {"cube": cube().shape, "gear 50k": gear(cell=0.027).shape}


def run_timing(name: str, shape, rules: str, model, n_jobs: int) -> dict:
    """``partsym detect`` end to end (detection and all output files), timed per stage."""
    from partsym.detect.detector import detect
    from partsym.detect.output import summary, write_detection

    params = dict(PAPER_RULES) if rules == "paper" else None
    started = time.perf_counter()
    detection = detect(shape, model=model, n_jobs=n_jobs, seed=0, params=params, **SCALES["default"])
    detected = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        write_detection(detection, Path(out))
    finished = time.perf_counter()
    return {
        "shape": name,
        "triangles": 0 if shape.faces is None else int(len(shape.faces)),
        "rules": rules,
        "seconds": {
            **{stage: round(detection.timings.get(stage, 0.0), 2) for stage in STAGES},
            "write": round(finished - detected, 2),
        },
        "total_s": round(finished - started, 2),
        "summary": summary(detection),
    }


def timing(model, n_jobs: int) -> list[dict]:
    """Rows of ``--timing``, printed as they come."""
    columns = (*STAGES, "write", "total")
    print(f"{'shape':<9} {'triangles':>9} {'rules':<8}" + "".join(f" {c:>7}" for c in columns)
          + "  found")  # fmt: skip
    rows = []
    for name, shape in timing_shapes().items():
        pair = []
        for rules in ("paper", "default"):
            row = run_timing(name, shape, rules, model, n_jobs)
            pair.append(row)
            print(
                f"{name:<9} {row['triangles']:>9} {rules:<8}"
                + "".join(f" {row['seconds'][s]:7.1f}" for s in (*STAGES, "write"))
                + f" {row['total_s']:7.1f}  {row['summary']}",
                flush=True,
            )
        print(f"{name}: default / paper rules total = {pair[1]['total_s'] / pair[0]['total_s']:.2f}")
        rows += pair
    return rows


KNOWN_HEAD = (
    f"{'case':<12} {'expected':>8} {'found':>6} {'sym':>4} {'IoU mean/min':>13} "
    f"{'cov mean/min':>13} {'pass':>4}  {'group':<13}"
    + "".join(f" {stage:>7}" for stage in (*STAGES, "total"))
)


def known_lines(row: dict) -> list[str]:
    """A ``--known`` row as table lines: one per expected symmetry."""
    lines = []
    # symmetries reported, "+k" for the likenesses ranked after them
    likenesses = row.get("likenesses", 0)
    reported = f"{row['detected'] - likenesses}" + (f"+{likenesses}" if likenesses else "")
    if not row["symmetries"]:  # a case without symmetry
        lines.append(
            f"{row['case']:<12} {0:>8} {'-':>6} {reported:>4} {'-':>13} {'-':>13} "
            f"{'yes' if row['passed'] else 'no':>4}  {'none':<13}"
            + "".join(f" {row['seconds'][s]:7.1f}" for s in STAGES)
            + f" {row['total_s']:7.1f}"
        )
    for expected in row["symmetries"]:
        iou, cov = expected["iou"], expected["coverage"]
        lines.append(
            f"{row['case']:<12} {expected['expected']:>8} {expected['found']:>6} "
            f"{reported:>4} {sum(iou) / len(iou):>6.2f}/{min(iou):<6.2f} "
            f"{sum(cov) / len(cov):>6.2f}/{min(cov):<6.2f} "
            f"{'yes' if expected['passed'] else 'no':>4}  {expected['detected_kind'] or '-':<13}"
            + "".join(f" {row['seconds'][s]:7.1f}" for s in STAGES)
            + f" {row['total_s']:7.1f}"
        )
    lines.extend(f"{'':<12} not passed: {problem}" for problem in row.get("problems", []))
    return lines


def main() -> None:
    from partsym.datasets.known import CASES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", choices=["default", "paper", "both"], default="default")
    parser.add_argument(
        "--model",
        default=None,
        help="encoder .pt, 'descriptor' (default: untrained; with --known the "
        "product default, partsym.constants.DEFAULT_MODEL)",
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    parser.add_argument(
        "--known", action="store_true", help="run the known-answer cases and score them"
    )
    parser.add_argument(
        "--timing",
        action="store_true",
        help="partsym detect end to end on the cube and a 50k-triangle mesh, paper rules vs defaults",
    )
    parser.add_argument(
        "--case",
        choices=list(CASES),
        action="append",
        help="with --known: only this case (repeatable)",
    )
    rule = parser.add_mutually_exclusive_group()
    rule.add_argument(
        "--split",
        action="store_true",
        help="with --known: detect.split_rejected on (partsym detect --split)",
    )
    rule.add_argument(
        "--paper-rule",
        action="store_true",
        help="with --known: detect.split_fallback off (partsym detect --paper-rule)",
    )
    args = parser.parse_args()
    scales = ["default", "paper"] if args.scale == "both" else [args.scale]
    if (args.case or args.split or args.paper_rule) and not args.known:
        parser.error("--case, --split and --paper-rule need --known")
    if args.timing:
        from partsym.constants import DEFAULT_MODEL

        rows = timing(args.model or DEFAULT_MODEL, args.jobs)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=2))
        return
    if args.known:
        from partsym.constants import DEFAULT_MODEL
        from partsym.detect.detector import verification_params

        model = args.model or DEFAULT_MODEL
        params = verification_params(args.split, args.paper_rule)
        rows = []
        for scale in scales:
            flag = ", --split" if args.split else ", --paper-rule" if args.paper_rule else ""
            print(f"{scale}: {SCALES[scale]}, model {model}{flag}")
            print(KNOWN_HEAD, flush=True)
            for name in args.case or CASES:
                rows.append(run_known(scale, model, name, args.jobs, params))
                print("\n".join(known_lines(rows[-1])), flush=True)
        print(
            f"{sum(row['passed'] for row in rows)} of {len(rows)} pass. expected: pieces; "
            "found: regions of the best-matching symmetry; sym: symmetries detected (+ likenesses); "
            "kind: that symmetry's group; IoU, cov(erage) per piece, 0 where unmatched"
        )
        if args.json:
            args.json.write_text(json.dumps(rows, indent=2))
        return
    model = args.model
    if model is None:
        import torch

        from partsym.nn.encoder import EncoderConfig, PatchEncoder

        torch.manual_seed(0)
        model = PatchEncoder(EncoderConfig())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        shape_path = chair_folder(Path(tmp))
        for scale in scales:
            rows.append(run(scale, model, shape_path, args.jobs))
            row = rows[-1]
            print(
                f"{scale}: {row['n_points']} points, {row['n_centres']} centres, sizes {row['sizes']}"
            )
            print("  " + "  ".join(f"{stage:>8}" for stage in (*STAGES, "total")))
            print(
                "  "
                + "  ".join(f"{row['seconds'][s]:8.1f}" for s in STAGES)
                + f"  {row['total_s']:8.1f}"
            )
            print(
                f"  {row['patches']} patches, {row['clusters']} clusters, {row['accepted']} accepted, rejected {row['rejected']}"
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
