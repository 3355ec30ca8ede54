"""Run the paper's ablations (config/ablations/*.yaml) and gather them into one table.

Each overlay is its own Snakemake run (its own results folder, `run: <name>`),
reusing every cached artefact whose parameters it does not change; the table
`results/ablations_{category}.csv` then lists, per ablation and model, the PSB and
PSPSB rows beside the default run's.

    .venv/bin/python scripts/ablations.py                      # all overlays, chair
    .venv/bin/python scripts/ablations.py --category table --only no_offset euclidean
    .venv/bin/python scripts/ablations.py --dry-run            # what each run would do
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]


def run_name(overlay: Path) -> str:
    return str(yaml.safe_load(overlay.read_text()).get("run", overlay.stem))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--category", default="chair", help="category slug (default chair)")
    parser.add_argument("--only", nargs="+", help="overlay names (default: all)")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--dry-run", action="store_true")
    args = parser.parse_args()
    snakemake = Path(sys.executable).with_name("snakemake")
    overlays = sorted((REPO / "config" / "ablations").glob("*.yaml"))
    if args.only:
        overlays = [o for o in overlays if o.stem in args.only]
    runs = [("default", None)] + [(run_name(o), o) for o in overlays]
    for name, overlay in runs:
        folder = "results" if name == "default" else f"results/{name}"
        targets = [f"{folder}/{bench}_{args.category}.csv" for bench in ("psb", "pspsb")]
        command = [str(snakemake), "--cores", str(args.cores), *(["-n"] if args.dry_run else [])]
        command += targets + (["--configfile", str(overlay)] if overlay else [])
        print(" ".join(command), flush=True)
        subprocess.run(command, cwd=REPO, check=True)
    if args.dry_run:
        return 0
    frames = []
    for name, _ in runs:
        folder = REPO / ("results" if name == "default" else f"results/{name}")
        for bench in ("psb", "pspsb"):
            table = pd.read_csv(folder / f"{bench}_{args.category}.csv")
            frames.append(table.assign(ablation=name, benchmark=bench))
    out = REPO / "results" / f"ablations_{args.category}.csv"
    table = pd.concat(frames, ignore_index=True)
    first = ["ablation", "benchmark", "model"]
    table[first + [c for c in table.columns if c not in first]].to_csv(out, index=False)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
