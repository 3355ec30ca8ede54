"""Whether the known blob is free of partial symmetries: reference d_ICP among its patches.

The known case ``blob`` (:func:`partsym.datasets.known.blob`) must hold no two
patches alike within ``delta_sim``, or a detection that finds such a pair is
right and the case wrong. This prints, for the blob as built now and for its
earlier default (60 wider bumps that left the ellipsoid's caps bare), the
pairs of the first ``--patches`` FPS-centred patches at each patch size whose
reference d_ICP (both directions, 60 restarts: :mod:`partsym.bench.retrieval`)
is within ``delta_sim``, and the smallest d_ICP; with ``--detect``, also how many
symmetries ``partsym detect --split`` (every rejected hypothesis split) finds on
each under sampling seeds 0-2.

    .venv/bin/python benchmarks/blob_reference.py                 # ~20 min on 2 cores
    .venv/bin/python benchmarks/blob_reference.py --sizes 512 --detect
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from partsym.bench.retrieval import build_retrieval_shape
from partsym.constants import DELTA_SIM
from partsym.datasets.known import blob

#: The blob of the known cases and its earlier default.
VARIANTS = {
    "blob (now)": {},
    "earlier (60 bumps)": {"bumps": 60, "heights": (0.1, 0.3), "widths": (0.1, 0.35)},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--patches", type=int, default=128)
    parser.add_argument("--sizes", type=int, nargs="+", default=[512, 1024, 2048])
    parser.add_argument("--detect", action="store_true", help="also partsym detect --split")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    print(f"{'variant':<20} {'size':>5} {'pairs':>6} {'within':>6} {'min d_ICP':>10}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name, options in VARIANTS.items():
            shape = blob(**options).shape
            path = Path(tmp) / "blob.obj"
            trimesh.Trimesh(shape.vertices, shape.faces, process=False).export(path)
            for size in args.sizes:
                reference = build_retrieval_shape(
                    path, patches=args.patches, size=size, n_jobs=args.threads
                )
                upper = reference.matrix[np.triu_indices(args.patches, k=1)]
                print(f"{name:<20} {size:>5} {len(upper):>6} "
                      f"{int((upper <= DELTA_SIM).sum()):>6} {upper.min():>10.5f}", flush=True)  # fmt: skip
            if args.detect:
                from partsym.detect.detector import detect

                found = [
                    len(detect(shape, model="descriptor", seed=seed, n_jobs=args.threads,
                               params={"split_rejected": True}).symmetries)  # fmt: skip
                    for seed in range(3)
                ]
                print(f"{name:<20} partsym detect --split, seeds 0-2: {found} symmetries")


if __name__ == "__main__":
    main()
