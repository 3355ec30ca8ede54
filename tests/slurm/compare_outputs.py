"""Compare two workflow working directories: a local run and a SLURM run of one target.

    python tests/slurm/compare_outputs.py LOCAL_DIR SLURM_DIR RUN

Equal means: the same run tables (results/RUN/*.csv, cell by cell) and the same
cached artefacts under results/cache (the same relative paths; .npz arrays,
Zarr arrays and attributes, Parquet tables and JSON files equal). Attributes that
record how long something took or where it ran are not compared. Exit status 0 when
equal, 1 otherwise (each difference on one line).
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

# Attribute keys that describe the execution, not the result.
VOLATILE = ("seconds", "elapsed", "time", "duration", "host", "created", "started", "finished")


def volatile(key: str) -> bool:
    key = key.lower()
    return any(word in key for word in VOLATILE)


def clean(value):
    """Drop volatile keys from nested attribute dicts."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items() if not volatile(str(k))}
    if isinstance(value, list):
        return [clean(v) for v in value]
    return value


def artefacts(root: Path) -> dict[str, Path]:
    """Relative path -> path of every artefact under results/cache (Zarr stores as one)."""
    found = {}
    cache = root / "results" / "cache"
    for path in sorted(cache.rglob("*")):
        rel = path.relative_to(cache)
        if any(part.endswith(".zarr") for part in rel.parts[:-1]):
            continue  # inside a store
        if "root" in rel.parts[2:3]:
            continue  # the generated dataset itself: compared through the index and clouds
        if path.suffix == ".zarr" or path.is_file():
            found[str(rel)] = path
    return found


def compare_zarr(a: Path, b: Path) -> list[str]:
    import zarr

    problems = []
    ga, gb = zarr.open_group(str(a), mode="r"), zarr.open_group(str(b), mode="r")
    if clean(dict(ga.attrs)) != clean(dict(gb.attrs)):
        problems.append("attributes differ")
    names_a = sorted(name for name, _ in ga.arrays())
    names_b = sorted(name for name, _ in gb.arrays())
    if names_a != names_b:
        problems.append(f"arrays {names_a} vs {names_b}")
    for name in set(names_a) & set(names_b):
        if not np.array_equal(ga[name][...], gb[name][...], equal_nan=True):
            problems.append(f"array {name} differs")
    groups_a = sorted(name for name, _ in ga.groups())
    groups_b = sorted(name for name, _ in gb.groups())
    if groups_a != groups_b:
        problems.append(f"groups {groups_a} vs {groups_b}")
    for name in set(groups_a) & set(groups_b):
        problems += [f"{name}/{p}" for p in compare_zarr(a / name, b / name)]
    return problems


def compare_file(a: Path, b: Path) -> list[str]:
    if a.suffix == ".npz":
        with np.load(a, allow_pickle=False) as za, np.load(b, allow_pickle=False) as zb:
            if sorted(za.files) != sorted(zb.files):
                return [f"keys {sorted(za.files)} vs {sorted(zb.files)}"]
            problems = []
            for key in za.files:
                va, vb = za[key], zb[key]
                if va.dtype.kind in "US" and key.lower().startswith("meta"):
                    va, vb = clean(json.loads(str(va))), clean(json.loads(str(vb)))
                    if va != vb:
                        problems.append(f"{key} differs")
                elif not np.array_equal(va, vb, equal_nan=va.dtype.kind == "f"):
                    problems.append(f"{key} differs")
            return problems
    if a.suffix == ".parquet":
        ta, tb = pd.read_parquet(a), pd.read_parquet(b)
        return [] if ta.equals(tb) else ["table differs"]
    if a.suffix == ".json":
        return [] if clean(json.loads(a.read_text())) == clean(json.loads(b.read_text())) else ["differs"]
    return [] if a.read_bytes() == b.read_bytes() else ["bytes differ"]


def main(local: Path, slurm: Path, run: str) -> int:
    warnings.filterwarnings("ignore", message=".*not recognized as a component")
    problems = []
    tables_a = sorted(p.name for p in (local / "results" / run).glob("*.csv"))
    tables_b = sorted(p.name for p in (slurm / "results" / run).glob("*.csv"))
    if not tables_a or tables_a != tables_b:
        problems.append(f"tables: {tables_a} vs {tables_b}")
    for name in set(tables_a) & set(tables_b):
        ta = pd.read_csv(local / "results" / run / name)
        tb = pd.read_csv(slurm / "results" / run / name)
        if not ta.equals(tb):
            problems.append(f"table {name} differs")
    found_a, found_b = artefacts(local), artefacts(slurm)
    if not found_a or sorted(found_a) != sorted(found_b):
        problems.append(f"artefacts: {sorted(set(found_a) ^ set(found_b)) or 'none'}")
    for rel in sorted(set(found_a) & set(found_b)):
        a, b = found_a[rel], found_b[rel]
        diff = compare_zarr(a, b) if a.suffix == ".zarr" else compare_file(a, b)
        problems += [f"{rel}: {p}" for p in diff]
    for line in problems:
        print(f"compare: {line}", file=sys.stderr)
    n_tables, n_artefacts = len(tables_a), len(found_a)
    if not problems:
        print(f"compare: {n_tables} tables and {n_artefacts} cached artefacts equal", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]))
