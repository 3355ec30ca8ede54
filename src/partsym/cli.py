"""The ``partsym`` command line.

Every command that reads a shape reports a bad file as one line
(``partsym: error: FILE: PROBLEM``) and exits non-zero; ``--debug`` shows the
traceback instead.

Exit status (:data:`EXIT_STATUS_HELP`): 0 success; 1 an internal error (a bug:
``--debug`` shows its traceback); 2 bad input or arguments; 3 the environment --
no space left, a disk quota, permission denied, a read-only file system, an
output path that is a file or whose folder is missing -- reported as
``partsym: error: PATH: CAUSE (nothing written)`` or ``(partial files removed)``:
a command that fails while writing removes what it had written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from partsym import __version__
from partsym.constants import DEFAULT_MODEL
from partsym.errors import EnvironmentProblem, PartsymError, environment_problem

EXIT_INPUT_ERROR = 2
EXIT_INTERNAL_ERROR = 1
#: No space, no permission, a read-only file system, an output path that is a file.
EXIT_ENVIRONMENT_ERROR = 3

EXIT_STATUS_HELP = """exit status:
  0  success
  1  internal error (a bug; --debug shows the traceback)
  2  bad input: a shape, file or argument that cannot be used
  3  the environment: no space left, permission denied, a read-only file system,
     an output path that is a file; the message names the path and says whether
     anything was written (a failed write removes its partial files)
"""


class _RunLog(logging.FileHandler):
    """``detect.log``, the run's log beside its outputs.

    A record that cannot be written (a full disk) stops the file's log quietly --
    logging would print a traceback for every record -- and :meth:`check` raises
    the error where the command can report it.
    """

    def __init__(self, path: Path):
        super().__init__(path, mode="w")
        self.path = path
        self.failure: OSError | None = None
        self.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        if self.failure is None:
            super().emit(record)

    def handleError(self, record: logging.LogRecord) -> None:
        error = sys.exc_info()[1]
        if isinstance(error, OSError):
            self.failure = error
        else:
            super().handleError(record)

    def check(self) -> None:
        """Raise the error that stopped the file's log, if any."""
        if self.failure is not None:
            raise self.failure

    def detach(self) -> None:
        """Stop logging to the file and close it."""
        logging.getLogger().removeHandler(self)
        # an unwritable log was reported by check(); closing must not hide that
        with contextlib.suppress(OSError):
            self.close()


def _cmd_synth(args: argparse.Namespace) -> int:
    from partsym.datasets import synthetic
    from partsym.io.store import output_files

    categories = args.categories or list(synthetic.CATEGORIES)
    known = synthetic.CATEGORIES + synthetic.EXTRA_CATEGORIES
    unknown = sorted(set(categories) - set(known))
    if unknown:
        raise PartsymError(f"unknown categories {unknown}; choose from {list(known)}")
    with output_files(args.out, listed=False):
        specs = synthetic.write_dataset(
            args.out,
            categories=categories,
            per_category=args.per_category,
            seed=args.seed,
            progress=not args.quiet,
        )
    counts = {c: sum(s.category == c for s in specs) for c in categories}
    print(json.dumps({"root": str(args.out), "shapes": len(specs), "per_category": counts}))
    return 0


def _cmd_sample(args: argparse.Namespace) -> int:
    from partsym.geometry.cloud import sample_shape
    from partsym.io import load_any, write_points_ply
    from partsym.io.artefacts import save_cloud
    from partsym.io.store import output_files

    shape = load_any(args.shape)
    cloud = sample_shape(shape, args.points, args.centres, seed=args.seed)
    out = Path(args.output)
    with output_files(out) as written:
        if out.suffix == ".npz":
            save_cloud(cloud, out)
            written.append(out)
        else:
            out.mkdir(parents=True, exist_ok=True)
            save_cloud(cloud, out / "cloud.npz")
            written.append(out / "cloud.npz")
            write_points_ply(
                out / "cloud.ply", cloud.points, normals=cloud.normals, labels=cloud.part
            )
            written.append(out / "cloud.ply")
    print(
        json.dumps(
            {
                "source": shape.source,
                "points": len(cloud),
                "centres": len(cloud.centres),
                "parts": len(cloud.meta["part_names"]),
                "written": [str(p) for p in written],
            }
        )
    )
    return 0


def _shape_points(path: str, n_points: int, seed: int):
    """Points of a shape file in its own coordinates: the file's points, or a mesh sample."""
    from partsym.geometry.cloud import sample_shape
    from partsym.io import load_any

    shape = load_any(path)
    if not shape.is_mesh:
        return shape.vertices
    return sample_shape(shape, n_points, 1, seed=seed).to_input_units()


def _cmd_icp(args: argparse.Namespace) -> int:
    from partsym.icp.align import DELTA_SIM, icp_align

    a = _shape_points(args.a, args.points, args.seed)
    b = _shape_points(args.b, args.points, args.seed)
    try:
        alignment = icp_align(a, b, restarts=args.restarts, seed=args.seed, method=args.method)
    except PartsymError as error:
        raise PartsymError(f"{args.a} vs {args.b}: {error}") from None
    print(
        json.dumps(
            {
                "a": args.a,
                "b": args.b,
                "distance": alignment.distance,
                "symmetric": alignment.distance <= DELTA_SIM,
                "delta_sim": DELTA_SIM,
                "matrix": alignment.matrix.tolist(),
                "reflection": bool(alignment.reflection),
                "translation": alignment.translation.tolist(),
                "scale": alignment.scale,
                "maps": "b = scale * a @ matrix.T + translation",
            },
            indent=2,
        )
    )
    return 0


def _cmd_index(args: argparse.Namespace) -> int:
    from partsym.datasets.index import build_index, write_index
    from partsym.io.store import output_files

    table = build_index(args.root, categories=args.categories)
    if args.output:
        with output_files(args.output):
            write_index(table, args.output)
    summary = table.groupby(["category", "split"]).size().unstack(fill_value=0)
    print(summary.to_string())
    return 0


def _cmd_detect(args: argparse.Namespace) -> int:
    from partsym.detect.detector import detect, verification_params
    from partsym.detect.output import summary, write_detection
    from partsym.io.store import output_files

    # All or nothing: a run that fails leaves no log and no partial outputs behind
    # (the log's lines went to stderr as well).
    with output_files(args.output) as run_files:
        args.output.mkdir(parents=True, exist_ok=True)
        log_file = _RunLog(args.output / "detect.log")
        run_files.append(log_file.path)
        logging.getLogger().addHandler(log_file)
        try:
            detection = detect(
                args.shape,
                model=args.model,
                seed=args.seed,
                n_points=args.points,
                n_centres=args.centres,
                sizes=tuple(args.sizes),
                grow=False if args.no_grow else None,
                params={
                    **(verification_params(args.split, args.paper_rule) or {}),
                    **({"likenesses": args.likenesses} if args.likenesses else {}),
                },
                n_jobs=args.jobs,
                progress=not args.quiet,
            )
            log_file.check()  # a full disk: found before writing the outputs
            written = write_detection(detection, args.output)
            run_files += written
            log_file.check()
        finally:
            log_file.detach()
    line = summary(detection)
    print(f"partsym: {args.shape}: {line}", file=sys.stderr)
    print(
        json.dumps(
            {
                "source": detection.cloud.meta.get("source"),
                "summary": line,
                "symmetries": len(detection.symmetries),
                "regions": [len(s.regions) for s in detection.symmetries],
                "counts": {k: v for k, v in detection.counts.items() if k != "centre_spacing"},
                "seconds": {k: round(v, 2) for k, v in detection.timings.items()},
                "written": [str(p) for p in written],
            }
        )
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="partsym",
        description="Partial extrinsic symmetry detection in 3D shapes.",
        epilog=EXIT_STATUS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"partsym {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    synth = commands.add_parser(
        "synth", help="write the embedded synthetic dataset (PartNet layout)"
    )
    synth.add_argument("--out", required=True, type=Path, help="dataset root to create")
    synth.add_argument(
        "--per-category", type=int, default=8, help="shapes per category (default 8)"
    )
    synth.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    synth.add_argument("--categories", nargs="+", help="PartNet category names (default: all)")
    synth.set_defaults(run=_cmd_synth)

    sample = commands.add_parser(
        "sample", help="sample a point cloud and FPS centres from one shape"
    )
    sample.add_argument("shape", help="mesh or point file, or a PartNet shape folder")
    sample.add_argument(
        "-o", "--output", required=True, help="folder (cloud.npz + cloud.ply) or a .npz file"
    )
    sample.add_argument(
        "--points", type=int, default=2**14, help="points to sample (default 16384)"
    )
    sample.add_argument("--centres", type=int, default=256, help="FPS patch centres (default 256)")
    sample.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    sample.set_defaults(run=_cmd_sample)

    icp = commands.add_parser(
        "icp", help="d_ICP between two shapes, and the transform mapping A onto B"
    )
    icp.add_argument("a", help="mesh or point file (or PartNet shape folder) A")
    icp.add_argument("b", help="mesh or point file (or PartNet shape folder) B")
    icp.add_argument(
        "--points", type=int, default=4096, help="points sampled from a mesh (default 4096)"
    )
    icp.add_argument("--restarts", type=int, default=30, help="ICP restarts (default 30)")
    icp.add_argument("--method", choices=["fast", "literal"], default="fast", help="default: fast")
    icp.add_argument("--seed", type=int, default=0, help="sampling and restart seed (default 0)")
    icp.set_defaults(run=_cmd_icp)

    index = commands.add_parser(
        "index", help="index a PartNet root (categories, splits, part counts)"
    )
    index.add_argument("root", help="folder holding data_v0 and stats")
    index.add_argument("--categories", nargs="+", help="PartNet category names (default: all)")
    index.add_argument("-o", "--output", help="write the index as Parquet")
    index.set_defaults(run=_cmd_index)

    detect_cmd = commands.add_parser(
        "detect", help="detect partial symmetries of one shape (symmetries.json, PLYs, preview)"
    )
    detect_cmd.add_argument("shape", help="mesh or point file, or a PartNet shape folder")
    detect_cmd.add_argument("-o", "--output", required=True, type=Path, help="output folder")
    detect_cmd.add_argument(
        "--model",
        default=DEFAULT_MODEL,
        help=f"pretrained-symcl, pretrained-symml (learned metrics on the descriptor), "
        f"pretrained-symcl-vn, pretrained-symml-vn (the paper's VN-DGCNN), descriptor, or "
        f"an encoder .pt file (default {DEFAULT_MODEL}: the best in detection on the "
        f"known answers and the real-mesh set, docs/training.md)",
    )
    detect_cmd.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    detect_cmd.add_argument(
        "--points", type=int, default=2**14, help="points to sample (default 16384)"
    )
    detect_cmd.add_argument(
        "--centres", type=int, default=256, help="FPS patch centres (default 256)"
    )
    detect_cmd.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[512, 1024, 2048],
        help="patch sizes (default 512 1024 2048)",
    )
    detect_cmd.add_argument("--no-grow", action="store_true", help="skip region growing")
    verification = detect_cmd.add_mutually_exclusive_group()
    verification.add_argument(
        "--split",
        action="store_true",
        help="split a hypothesis whose regions are not all within delta_sim into groups "
        "that are, instead of rejecting it (the paper's rule)",
    )
    verification.add_argument(
        "--paper-rule",
        action="store_true",
        help="the paper's rule alone: where no hypothesis passes, report nothing "
        "(default: split the rejected ones then, as --split does)",
    )
    detect_cmd.add_argument(
        "--likenesses",
        choices=["drop", "last", "keep"],
        default=None,
        help="symmetries whose copies slide along the surface or share one place: "
        "last (default) reports them after the others, marked '(likeness)', drop "
        "leaves them out, keep does not test",
    )
    detect_cmd.add_argument(
        "--jobs", type=int, default=2, help="worker processes/threads (default 2)"
    )
    detect_cmd.set_defaults(run=_cmd_detect)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``partsym`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("partsym: interrupted", file=sys.stderr)
        return 130
    except Exception as raised:
        if args.debug:
            raise
        error: Exception = raised
        if isinstance(error, OSError):
            # a full or unwritable disk met outside a command's own outputs (a cache,
            # a temporary folder, an unreadable input); any other OSError is a bug
            error = environment_problem(error, written=None) or error
        if isinstance(error, EnvironmentProblem):
            print(f"partsym: error: {error}", file=sys.stderr)
            return EXIT_ENVIRONMENT_ERROR
        if isinstance(error, PartsymError):
            print(f"partsym: error: {error}", file=sys.stderr)
            return EXIT_INPUT_ERROR
        # one line for users; --debug for developers
        detail = " ".join(str(error).split())[:300]
        print(
            f"partsym: error: internal error {type(error).__name__}: {detail} (rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
