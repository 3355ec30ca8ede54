"""The benchmark report on synthetic inputs: files exist, tables and figures present."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from partsym.bench.metrics import shape_metrics
from partsym.bench.sweep import CalibrationShape, sweep_thresholds
from partsym.bench.tables import shape_record, summarize
from partsym.report.figures import plot_group_panels, plot_growth_curves
from partsym.report.page import markdown_table, write_report
from partsym.report.runtimes import read_benchmark_tsv, runtime_table

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def _benchmark(path, seconds, rss, cpu="1.5"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEADER + f"{seconds}\t0:00:0{int(seconds)}\t{rss}\t1\t1\t1\t0\t0\t50\t{cpu}\n")
    return path


def test_runtime_table_aggregates_per_rule(tmp_path):
    root = tmp_path / "benchmarks"
    _benchmark(root / "icp" / "a.tsv", 2.0, 100.0)
    _benchmark(root / "icp" / "b.tsv", 4.0, 300.0)
    _benchmark(root / "sample" / "a.tsv", 1.0, "NA", cpu="-")
    table = runtime_table(root)
    assert table["rule"].tolist() == ["icp", "sample"]
    icp = table.iloc[0]
    assert (icp["jobs"], icp["total_s"], icp["mean_s"], icp["max_s"]) == (2, 6.0, 3.0, 4.0)
    assert icp["max_rss_mb"] == 300.0 and icp["cpu_s"] == 3.0
    assert np.isnan(table.iloc[1]["max_rss_mb"]) and np.isnan(table.iloc[1]["cpu_s"])
    assert runtime_table([]).empty


def test_benchmark_file_with_rule_name_column(tmp_path):
    path = tmp_path / "x.tsv"
    path.write_text("s\th:m:s\tmax_rss\trule_name\n0.5\t0:00:00\t10\ttrain_symcl\n")
    assert read_benchmark_tsv(path)["s"].tolist() == [0.5]
    assert runtime_table([path])["rule"].tolist() == ["train_symcl"]
    bad = tmp_path / "bad.tsv"
    bad.write_text("a\tb\n1\t2\n")
    with pytest.raises(ValueError, match="benchmark"):
        read_benchmark_tsv(bad)


def test_markdown_table():
    text = markdown_table(pd.DataFrame({"model": ["a|b"], "IoU": [0.5], "COV": [float("nan")]}))
    assert text.splitlines() == ["| model | IoU | COV |", "|---|---|---|", "| a\\|b | 0.5000 | – |"]
    small = markdown_table(pd.DataFrame({"threshold": [0.00025, 0.0]}))
    assert small.splitlines()[2:] == ["| 0.00025 |", "| 0.0000 |"]


def _figures(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(300, 3))
    groups = [np.arange(0, 50), np.arange(50, 90)]
    render = plot_group_panels(
        points,
        {"GT": groups, "SymCL": groups[:1], "SymML": [np.arange(40, 120)]},
        tmp_path / "src" / "render.png",
        title="shape 1",
        max_points=200,
    )
    growth = plot_growth_curves(
        {"Symmetry 1": [0.002, 0.004, 0.009, 0.02], "Symmetry 2": [0.001, 0.015]},
        tmp_path / "src" / "growth.png",
        steps=[[0, 10, 20, 40], [0, 5]],
        chosen=[20, 0],
    )
    return render, growth


def test_figures_are_png(tmp_path, read_png):
    """Decoded, of the figure's size, and drawn in the groups' colours (not blank).

    Sizes: figsize x dpi 110 (3 panels of 3.2 x 3.4 in; 6.0 x 3.8 in). Colours:
    Tab10 blue and orange for the first and second group or curve, light grey for
    points of no group. Pixel counts measured: 38-60 blue and 27 orange pixels per
    panel, 600 blue and 290 orange curve pixels; the bounds leave ~2x margin.
    """
    render_path, growth_path = _figures(tmp_path)
    render = read_png(render_path)
    assert render.size == (1056, 374) and render.distinct_colours > 100
    width = render.size[0] // 3
    gt, symcl, symml = (render.crop(k * width, (k + 1) * width) for k in range(3))
    for panel in (gt, symcl, symml):
        assert panel.count("#d0d0d0") > 100  # the points of no group
        assert panel.count("#1f77b4") > 15  # the first group
    assert gt.count("#ff7f0e") > 10  # GT has a second group ...
    assert symcl.count("#ff7f0e") == 0 and symml.count("#ff7f0e") == 0  # ... the others do not
    growth = read_png(growth_path)
    assert growth.size == (660, 418) and growth.distinct_colours > 100
    assert growth.count("#1f77b4") > 300 and growth.count("#ff7f0e") > 150
    with pytest.raises(ValueError, match="up"):
        plot_group_panels(np.zeros((3, 3)), {"GT": []}, tmp_path / "x.png", up="w")
    with pytest.raises(ValueError, match="steps"):
        plot_growth_curves([[0.1, 0.2]], tmp_path / "y.png", steps=[[0, 1, 2]])


def test_write_report(tmp_path):
    a, b = list(range(10)), list(range(10, 20))
    per_shape = pd.DataFrame(
        [
            shape_record("s1", "symcl", shape_metrics([a, b], [a, b], group_icp=[0.001, 0.002])),
            shape_record("s1", "symml", shape_metrics([a + b], [a, b], group_icp=[0.003])),
        ]
    )
    table = summarize(per_shape)
    distances = np.array([[0.0, 0.01, 1.0], [0.01, 0.0, 1.0], [1.0, 1.0, 0.0]])
    calibration = [CalibrationShape(distances, [[0, 1]], np.repeat(np.arange(3), 2), split="val")]
    _, sweep = sweep_thresholds(calibration, candidates=[0.005, 0.05, 2.0])
    runtimes = runtime_table([_benchmark(tmp_path / "benchmarks" / "icp" / "a.tsv", 2.0, 10.0)])
    render, growth = _figures(tmp_path)

    out = write_report(
        tmp_path / "report",
        pspsb_tables={"chair": table},
        psb_tables={"chair": table},
        sweeps={"symcl / chair": sweep},
        runtimes=runtimes,
        figures={"GT vs SymCL vs SymML": render, "Region growing": growth},
        notes="Synthetic test run.",
        params={"bench.iou_points": 4096},
    )
    markdown = out["markdown"].read_text()
    page = out["html"].read_text()
    assert "## PSPSB (pre-segmented)" in markdown and "## PSB (full shape, verified" in markdown
    assert "| model | ICP | IoU | COV | #Models |" in markdown
    assert "| symcl | 0.0015 | 1.0000 | 1.0000 | 1 |" in markdown
    assert "![GT vs SymCL vs SymML](figures/render.png)" in markdown
    assert "figures/sweep_symcl___chair.png" in markdown
    assert "| icp | 1 | 2.0000 |" in markdown
    assert page.count("<table") == 5  # 2 benchmarks, sweep choice, runtimes, parameters
    assert page.count("data:image/png;base64,") == 3
    for name in ("render.png", "growth.png", "sweep_symcl___chair.png"):
        assert (tmp_path / "report" / "figures" / name).is_file()
    assert len(out["figures"]) == 3


def test_report_runtimes_keep_to_this_runs_stage_keys(tmp_path):
    """results/logs holds every config's jobs; the report counts its own only."""
    from partsym.workflow.bench_jobs import _run_benchmarks

    header = "s\th:m:s\tmax_rss\tcpu_time\n"
    files = {
        "sample/aaaa/chair-train-000.benchmark.tsv": 1.0,
        "sample/aaaa/chair-test-000.benchmark.tsv": 2.0,
        "sample/bbbb/chair-train-000.benchmark.tsv": 100.0,  # another config's key
        "train/symcl/k1.benchmark.tsv": 10.0,
        "train/symcl/k2.benchmark.tsv": 1000.0,
    }
    for name, seconds in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(header + f"{seconds}\t0:00:01\t10\t{seconds}\n")
    table = _run_benchmarks(tmp_path, ["sample/aaaa", "train/symcl/k1.benchmark.tsv", "icp/none"])
    rows = table.set_index("rule")
    assert rows.loc["sample", "jobs"] == 2 and rows.loc["sample", "total_s"] == 3.0
    assert rows.loc["train", "jobs"] == 1 and rows.loc["train", "total_s"] == 10.0
    assert _run_benchmarks(tmp_path, None).set_index("rule").loc["sample", "jobs"] == 3
    assert _run_benchmarks(tmp_path, ["icp/none"]) is None


def test_stage_resources_counts_the_shapes_of_batch_jobs(tmp_path):
    """scripts/stage_resources.py divides a batch job's time by its manifest's shapes."""
    import subprocess
    import sys

    header = "s\th:m:s\tmax_rss\tcpu_time\n"
    logs, cache = tmp_path / "results/logs", tmp_path / "results/cache"
    for batch, seconds, shapes in (("chair-train-000", 10.0, 4), ("chair-test-000", 5.0, 1)):
        tsv = logs / "icp/k1" / f"{batch}.benchmark.tsv"
        tsv.parent.mkdir(parents=True, exist_ok=True)
        tsv.write_text(header + f"{seconds}\t0:00:10\t100\t{2 * seconds}\n")
        manifest = cache / "icp/k1/batches" / f"{batch}.json"
        manifest.parent.mkdir(parents=True, exist_ok=True)
        manifest.write_text(json.dumps({"shapes": [{"sid": str(i)} for i in range(shapes)]}))
    train = logs / "train/symcl/k2.benchmark.tsv"
    train.parent.mkdir(parents=True)
    train.write_text(header + "30.0\t0:00:30\t500\t60.0\n")
    script = Path(__file__).resolve().parents[2] / "scripts" / "stage_resources.py"
    out = subprocess.run([sys.executable, str(script), "--results", str(tmp_path / "results")],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()[2:]}
    # jobs, shapes, wall_s, cpu_s, max_job_wall_s, max_rss_mb, wall/shape, cpu/shape
    assert rows["icp"][:3] == ["2", "5", "15.0"] and rows["icp"][6:] == ["3.0", "6.0"]
    assert rows["train"][:2] == ["1", "1"] and rows["train"][6] == "30.0"
