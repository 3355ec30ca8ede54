"""Make the pictures of ``docs/detect.md``: what ``partsym detect`` shows a user.

Runs ``partsym detect`` (the package API, default model and scale) on the known cube
and table (:mod:`partsym.datasets.known`) and on real meshes no one here made (from
the real-mesh set's cache, ``results/cache/real/meshes``, built by
``benchmarks/bench_retrieval.py --real``), copies each ``preview.png`` to
``docs/images/detect_<name>.png``, and screenshots the cube's ``index.html`` in
headless chromium (``docs/images/detect_cube_viewer.png``; skipped without
chromium: ``scripts/system-deps.sh --viewer``). Prints one summary line per shape.

    .venv/bin/python scripts/detect_gallery.py [--real wheel-pymeshlab_cow.obj ...] [--out docs/images]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from partsym.datasets.known import known_case  # noqa: E402
from partsym.detect.detector import detect  # noqa: E402
from partsym.detect.output import summary, write_detection  # noqa: E402
from partsym.io import load_any  # noqa: E402

REAL = REPO / "results" / "cache" / "real" / "meshes"
DEFAULT_REAL = ("wheel-pymeshlab_cow.obj", "openscad-Old_example006.stl", "openscad-Old_example018.stl")


def screenshot(page: Path, shot: Path, size: str = "1000,640") -> bool:
    """Headless chromium's picture of a local page (False without chromium)."""
    chromium = shutil.which("chromium")
    if chromium is None:
        return False
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=angle",
             "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
             f"--user-data-dir={profile}", f"--screenshot={shot}", f"--window-size={size}",
             page.as_uri()],
            capture_output=True, timeout=180, check=False,
        )  # fmt: skip
    return shot.exists()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real", nargs="*", default=list(DEFAULT_REAL),
                        help=f"mesh files under {REAL} (or paths)")  # fmt: skip
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "images")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    shapes = {name: known_case(name).shape for name in ("cube", "table")}
    for name in args.real:
        path = Path(name) if Path(name).exists() else REAL / name
        if not path.exists():
            print(f"{path}: not found (build the real-mesh set: bench_retrieval.py --real)")
            continue
        shapes[path.stem] = load_any(path)
    with tempfile.TemporaryDirectory() as tmp:
        for name, shape in shapes.items():
            out = Path(tmp) / name
            detection = detect(shape, seed=0, n_jobs=args.jobs)
            write_detection(detection, out)
            shutil.copyfile(out / "preview.png", args.out / f"detect_{name}.png")
            total = sum(detection.timings.values())
            print(f"{name}: {summary(detection)} ({total:.1f} s) -> detect_{name}.png")
            if name == "cube":
                shot = args.out / "detect_cube_viewer.png"
                print(f"cube viewer: {'-> ' + shot.name if screenshot(out / 'index.html', shot) else 'no chromium'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
