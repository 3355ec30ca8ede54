"""Run the paper's ablations (config/ablations/*.yaml) and gather them into one table.

Each overlay is its own Snakemake run (its own results folder, `run: <name>`),
reusing every cached artefact whose parameters it does not change; the table
then lists, per ablation and model, the PSB and PSPSB rows beside the base run's.
On the default config the runs are `results/<overlay>/` and the table
`results/ablations_{category}.csv`; with `--base config/bench.yaml` (the
benchmark run, issue 16) they are `results/<base run>_<overlay>/` and the table
`results/<base run>/ablations_{category}.csv`. `--models` keeps only those
models in every run (the paper ablates SymCL alone: `--models symcl` trains
nothing else), through a generated overlay stacked last; the base run itself
keeps all its models, and the table takes its rows of those models.

    .venv/bin/python scripts/ablations.py                      # all overlays, chair
    .venv/bin/python scripts/ablations.py --category table --only no_offset euclidean
    .venv/bin/python scripts/ablations.py --base config/bench.yaml --models symcl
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
    parser.add_argument(
        "--base", type=Path, help="a config stacked under every overlay (e.g. config/bench.yaml)"
    )
    parser.add_argument("--models", nargs="+", help="bench.models of every run (default: all)")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--dry-run", action="store_true")
    args = parser.parse_args()
    snakemake = Path(sys.executable).with_name("snakemake")
    overlays = sorted((REPO / "config" / "ablations").glob("*.yaml"))
    if args.only:
        overlays = [o for o in overlays if o.stem in args.only]
    base_run = run_name(args.base) if args.base else None
    prefix = f"{base_run}_" if base_run else ""
    runs = [(base_run or "default", None)] + [(prefix + run_name(o), o) for o in overlays]
    generated = REPO / "results" / "ablation_overlays"
    for name, overlay in runs:
        folder = "results" if name == "default" else f"results/{name}"
        targets = [f"{folder}/{bench}_{args.category}.csv" for bench in ("psb", "pspsb")]
        configs = [args.base] if args.base else []
        if overlay:
            configs.append(overlay)
        if overlay and (args.base or args.models):
            # the run's own name (an overlay's `run` would reuse the default-scale
            # folder) and the models kept, as the last overlay
            generated.mkdir(parents=True, exist_ok=True)
            last = generated / f"{name}.yaml"
            settings: dict = {"run": name}
            if args.models:
                settings["bench"] = {"models": list(args.models)}
            last.write_text(yaml.safe_dump(settings, sort_keys=True))
            configs.append(last)
        command = [str(snakemake), "--cores", str(args.cores), "--rerun-incomplete",
                   *(["-n"] if args.dry_run else [])]  # fmt: skip
        if configs:
            command += ["--configfile", *map(str, configs)]
        command += ["--", *targets]
        print(" ".join(command), flush=True)
        subprocess.run(command, cwd=REPO, check=True)
    if args.dry_run:
        return 0
    frames = []
    for name, _ in runs:
        folder = REPO / ("results" if name == "default" else f"results/{name}")
        for bench in ("psb", "pspsb"):
            table = pd.read_csv(folder / f"{bench}_{args.category}.csv")
            if args.models:
                table = table[table["model"].isin(args.models)]
            frames.append(table.assign(ablation=name, benchmark=bench))
    out_folder = REPO / "results" / (base_run or "")
    out = out_folder / f"ablations_{args.category}.csv"
    table = pd.concat(frames, ignore_index=True)
    first = ["ablation", "benchmark", "model"]
    table[first + [c for c in table.columns if c not in first]].to_csv(out, index=False)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
