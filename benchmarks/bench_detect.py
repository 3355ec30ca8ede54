"""Detection end to end on one generated chair: seconds per stage.

A chair of the embedded synthetic generator (PartNet layout, written to a temporary
folder) goes through :func:`partsym.detect.detect` -- sampling, geodesic patches,
embedding, HDBSCAN, regions + ICP verification, growing -- with one shared
``GeodesicSolver`` and two workers. Two scales: the default configuration
(2^14 points, 256 centres, sizes 512/1024/2048) and the paper's (2^16 points,
2^11 centres, sizes 512..8192). Target at paper scale: <= 120 s on two cores.

The embedder is an untrained ``PatchEncoder`` (the trained ones cost the same per
patch), or ``--model descriptor`` / a ``.pt`` file.

Usage::

    python benchmarks/bench_detect.py --scale default
    python benchmarks/bench_detect.py --scale paper
    python benchmarks/bench_detect.py --scale both --json out.json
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", choices=["default", "paper", "both"], default="default")
    parser.add_argument(
        "--model", default=None, help="encoder .pt, 'descriptor' (default: untrained)"
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args()
    model = args.model
    if model is None:
        import torch

        from partsym.nn.encoder import EncoderConfig, PatchEncoder

        torch.manual_seed(0)
        model = PatchEncoder(EncoderConfig())
    scales = ["default", "paper"] if args.scale == "both" else [args.scale]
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
