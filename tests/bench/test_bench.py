"""Benchmark metrics, PSPSB/PSB adapters, the threshold sweep and the tables."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pandas as pd
import pytest

from partsym import bench
from partsym.bench.metrics import cosine_distances, iou_matrix, iou_points, shape_metrics
from partsym.bench.psb import evaluate_psb_shape
from partsym.bench.pspsb import evaluate_pspsb_shape, pspsb_point_groups, pspsb_predict
from partsym.bench.sweep import CalibrationShape, candidate_thresholds, sweep_thresholds
from partsym.bench.tables import (
    read_per_shape,
    shape_record,
    summarize,
    write_per_shape,
    write_summary,
)
from partsym.report.figures import plot_sweep

A = list(range(0, 10))
B = list(range(10, 20))


# ----------------------------------------------------------------- one shape


def test_perfect_prediction():
    m = shape_metrics([B, A], [A, B], group_icp=[0.001, 0.003], truth_icp=[0.002, 0.002])
    assert (m.n_pred, m.n_gt, m.iou, m.cov) == (2, 2, 1.0, 1.0)
    assert m.icp == pytest.approx(0.002)
    assert m.gt_icp == pytest.approx(0.002)
    assert m.best_match == (1, 0)


def test_empty_prediction_is_not_scored():
    m = shape_metrics([], [A, B], truth_icp=[0.001, 0.003])
    assert m.n_pred == 0 and m.n_gt == 2
    assert math.isnan(m.icp) and math.isnan(m.iou) and math.isnan(m.cov)
    assert m.gt_icp == pytest.approx(0.002)


def test_over_segmentation_halves_iou_but_covers():
    m = shape_metrics([A[:5], A[5:]], [A])
    assert m.iou == pytest.approx(0.5)
    assert m.cov == 1.0
    assert m.best_match == (0, 0)


def test_under_segmentation_ties_go_to_first_truth():
    m = shape_metrics([A + B], [A, B])
    assert m.iou == pytest.approx(0.5)
    assert m.cov == pytest.approx(0.5)
    assert m.best_match == (0,)


def test_overlapping_predictions():
    # P2 = 5..19 meets A in 5 of 20 points (0.25) and B in 10 of 15 (2/3)
    m = shape_metrics([A, list(range(5, 20))], [A, B])
    assert m.iou == pytest.approx((1.0 + 2.0 / 3.0) / 2.0)
    assert m.cov == 1.0
    assert m.best_match == (0, 1)


def test_disjoint_prediction_matches_nothing():
    m = shape_metrics([list(range(20, 30))], [A])
    assert (m.iou, m.cov, m.n_covered, m.best_match) == (0.0, 0.0, 0, (-1,))


def test_predictions_without_truth():
    m = shape_metrics([A], [], group_icp=[0.004])
    assert m.iou == 0.0 and math.isnan(m.cov) and m.icp == pytest.approx(0.004)


def test_duplicate_indices_are_a_set():
    assert iou_matrix([[1, 1, 2]], [[1, 2, 2, 3]])[0, 0] == pytest.approx(2 / 3)


def test_metric_inputs_are_validated():
    with pytest.raises(ValueError, match="group_icp"):
        shape_metrics([A], [A], group_icp=[0.1, 0.2])
    with pytest.raises(ValueError, match="negative"):
        shape_metrics([[-1, 2]], [A])


# ----------------------------------------------------------------- PSPSB


def _five_parts():
    d = np.ones((5, 5))
    np.fill_diagonal(d, 0.0)
    for (i, j), v in {(0, 1): 0.001, (1, 2): 0.002, (3, 4): 0.5}.items():
        d[i, j] = d[j, i] = v
    return d


def test_pspsb_grouping_from_distances():
    d = _five_parts()
    assert pspsb_predict(d, 0.01) == [[0, 1, 2]]
    assert pspsb_predict(d, 0.6) == [[0, 1, 2], [3, 4]]
    assert pspsb_predict(d, 0.0001) == []


def test_cosine_distances():
    z = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 3.0], [-1.0, 0.0]])
    d = cosine_distances(z)
    assert d[0, 1] == pytest.approx(0.0) and d[0, 2] == pytest.approx(1.0)
    assert d[0, 3] == pytest.approx(2.0) and np.allclose(d, d.T)


def test_pspsb_shape_metrics():
    point_part = np.repeat(np.arange(5), 2)  # two IoU points per part
    part_icp = _five_parts() * 0.01
    m, predicted = evaluate_pspsb_shape(
        _five_parts(), 0.01, [[0, 1, 2], [3, 4]], point_part, part_icp
    )
    assert predicted == [[0, 1, 2]]
    assert (m.iou, m.cov) == (1.0, 0.5)
    assert m.icp == pytest.approx(0.01)  # max over parts 0-2: d(0,2) = 1.0 * 0.01
    assert m.gt_icp == pytest.approx((0.01 + 0.005) / 2)


def test_pspsb_point_groups_and_iou_points():
    clouds = [np.random.default_rng(i).normal(size=(30, 3)) + 5 * i for i in range(3)]
    points, part = iou_points(clouds, n_points=40)
    assert points.shape == (40, 3) and part.shape == (40,)
    assert set(part.tolist()) == {0, 1, 2}  # far-apart parts are all sampled
    for i in range(3):  # each label is right
        rows = part == i
        assert np.all(np.isin(points[rows].round(9), clouds[i].round(9)).all(axis=1))
    few, few_part = iou_points(clouds, n_points=1000)
    assert len(few) == 90 and np.bincount(few_part).tolist() == [30, 30, 30]
    groups = pspsb_point_groups([[0, 2]], np.array([0, 1, 2, 2, -1]))
    assert groups[0].tolist() == [0, 2, 3]


# ----------------------------------------------------------------- PSB


def test_psb_shape_metrics():
    point_part = np.array([0] * 4 + [1] * 4 + [2] * 4 + [-1] * 4)
    symmetries = [[[0, 1, 2, 3], [4, 5, 6, 7]], [[8, 9], [12, 13]]]
    region_icp = [np.array([[0.0, 0.002], [0.003, 0.0]]), 0.008]
    part_icp = np.full((3, 3), 0.004)
    m = evaluate_psb_shape(symmetries, region_icp, [[0, 1]], point_part, part_icp)
    assert m.best_match == (0, -1)
    assert m.iou == pytest.approx(0.5) and m.cov == 1.0
    assert m.icp == pytest.approx((0.003 + 0.008) / 2)
    assert m.gt_icp == pytest.approx(0.004)
    with pytest.raises(ValueError, match="outside the cloud"):
        evaluate_psb_shape([[[0], [99]]], None, [[0, 1]], point_part)


# ----------------------------------------------------------------- sweep


def _calibration_shape(pairs, n_parts, truth, sid="s", split="train"):
    d = np.ones((n_parts, n_parts))
    np.fill_diagonal(d, 0.0)
    for (i, j), v in pairs.items():
        d[i, j] = d[j, i] = v
    return CalibrationShape(d, truth, np.repeat(np.arange(n_parts), 2), d, sid=sid, split=split)


def test_sweep_picks_best_iou_then_cov():
    shape = _calibration_shape(
        {(0, 1): 0.01, (2, 3): 0.05, (0, 4): 0.3, (2, 4): 0.3}, 5, [[0, 1], [2, 3]]
    )
    threshold, sweep = sweep_thresholds([shape], candidates=[0.005, 0.02, 0.1, 0.5])
    assert threshold == 0.1
    assert sweep["n_models"].tolist() == [0, 1, 1, 1]
    assert sweep["IoU"].tolist()[1:] == pytest.approx([1.0, 1.0, 0.4])
    assert sweep["COV"].tolist()[1:] == pytest.approx([0.5, 1.0, 0.5])
    assert sweep["chosen"].tolist() == [False, False, True, False]
    assert sweep.loc[2, "pair_f1"] == pytest.approx(1.0)


def test_sweep_needs_enough_models():
    exact = _calibration_shape({(0, 1): 0.001}, 2, [[0, 1]], sid="exact")
    loose = _calibration_shape({(0, 1): 0.05, (0, 2): 0.06, (1, 2): 0.06}, 3, [[0, 1]], sid="loose")
    candidates = [0.002, 0.055, 0.07]
    assert sweep_thresholds([exact, loose], candidates=candidates)[0] == 0.055
    unguarded = sweep_thresholds([exact, loose], candidates=candidates, min_models_fraction=0)
    assert unguarded[0] == 0.002


def test_sweep_criteria():
    shape = _calibration_shape({(0, 1): 0.01, (2, 3): 0.05}, 4, [[0, 1], [2, 3]])
    for criterion in bench.CRITERIA:
        assert sweep_thresholds([shape], candidates=[0.02, 0.1], criterion=criterion)[0] == 0.1
    with pytest.raises(ValueError, match="criterion"):
        sweep_thresholds([shape], criterion="cov")


def test_sweep_refuses_test_shapes_and_takes_only_calibration_inputs():
    parameters = inspect.signature(sweep_thresholds).parameters
    assert not any("test" in name for name in parameters)
    shape = _calibration_shape({(0, 1): 0.01}, 2, [[0, 1]], split="test")
    with pytest.raises(ValueError, match="test"):
        sweep_thresholds([shape], candidates=[0.1])


def test_candidates_come_from_calibration_distances():
    shape = _calibration_shape({(0, 1): 0.01, (2, 3): 0.05}, 4, [[0, 1], [2, 3]])
    candidates = candidate_thresholds([shape], sweep_points=5, extra=())
    observed = set(np.unique(shape._upper).tolist())
    assert set(candidates.tolist()) <= observed
    assert {0.01, 1.0} <= set(candidates.tolist())
    with_paper = candidate_thresholds([shape], sweep_points=5)
    assert set(bench.PAPER_THRESHOLDS) <= set(with_paper.tolist())
    _, sweep = sweep_thresholds([shape], sweep_points=5)
    assert len(sweep) == len(with_paper)


def test_plot_sweep(tmp_path, read_png):
    shape = _calibration_shape({(0, 1): 0.01}, 3, [[0, 1]])
    _, sweep = sweep_thresholds([shape], candidates=[0.005, 0.02, 0.5])
    plot_sweep(sweep, tmp_path / "sweep.png")
    image = read_png(tmp_path / "sweep.png")
    assert image.size == (704, 440) and image.distinct_colours > 100  # 6.4 x 4.0 in at 110 dpi
    # The curves in Matplotlib's first three colours (IoU, COV, pair F1; here IoU, COV
    # and F1 coincide, so F1, drawn last, covers most of them) and #Models in grey.
    # Measured: 1208 green, 996 grey, 59 blue and 58 orange pixels; bounds at ~half.
    assert image.count("#2ca02c") > 500 and image.count("#808080") > 400
    assert image.count("#1f77b4") > 25 and image.count("#ff7f0e") > 25


# ----------------------------------------------------------------- tables


def _per_shape():
    rows = []
    cases = {
        "symcl": [
            (
                "s1",
                shape_metrics([A, B], [A, B], group_icp=[0.001, 0.003], truth_icp=[0.002, 0.002]),
            ),
            ("s2", shape_metrics([A + B], [A, B], group_icp=[0.004], truth_icp=[0.001, 0.001])),
            ("s3", shape_metrics([], [A], truth_icp=[0.003])),
            ("s4", shape_metrics([A], [], group_icp=[0.006])),
        ],
        "symml": [
            ("s1", shape_metrics([], [A, B], truth_icp=[0.002, 0.002])),
            ("s2", shape_metrics([], [A, B], truth_icp=[0.001, 0.001])),
            ("s3", shape_metrics([], [A], truth_icp=[0.003])),
            ("s4", shape_metrics([], [])),
        ],
    }
    for model, shapes in cases.items():
        for sid, metrics in shapes:
            rows.append(shape_record(sid, model, metrics, category="chair", threshold=0.1))
    return pd.DataFrame(rows)


def test_summary_aggregates_over_shapes_with_predictions():
    summary = summarize(_per_shape())
    assert summary["model"].tolist() == ["symcl", "symml"]
    cl, ml = summary.iloc[0], summary.iloc[1]
    assert cl["#Models"] == 3 and cl["n_shapes"] == 4
    assert cl["ICP"] == pytest.approx((0.002 + 0.004 + 0.006) / 3)
    assert cl["IoU"] == pytest.approx((1.0 + 0.5 + 0.0) / 3)
    assert cl["COV"] == pytest.approx((1.0 + 0.5) / 2)  # s4 has nothing to cover
    assert cl["gt_icp"] == pytest.approx((0.002 + 0.001 + 0.003) / 3)
    assert cl["n_shapes_with_gt"] == 3 and cl["threshold"] == 0.1
    assert ml["#Models"] == 0 and math.isnan(ml["IoU"]) and math.isnan(ml["ICP"])
    assert ml["gt_icp"] == pytest.approx(cl["gt_icp"])


def test_bootstrap_interval_of_a_mean():
    from partsym.bench.tables import bootstrap_interval

    assert bootstrap_interval(np.full(9, 0.25)) == (0.25, 0.25)
    assert all(math.isnan(v) for v in bootstrap_interval(np.full(4, np.nan)))
    # the normal theory interval of a mean: mean +- 1.96 sd / sqrt(n), within 10 %
    values = np.random.default_rng(5).normal(0.5, 0.1, size=400)
    lo, hi = bootstrap_interval(values)
    half = 1.96 * values.std() / np.sqrt(len(values))
    assert lo < values.mean() < hi
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    assert (lo, hi) == bootstrap_interval(values)  # deterministic
    # shapes that do not count (NaN) widen it: fewer values in each resample
    sparse = np.where(np.arange(400) % 4 == 0, values, np.nan)
    lo_sparse, hi_sparse = bootstrap_interval(sparse)
    assert hi_sparse - lo_sparse > 1.5 * (hi - lo)


def test_summary_intervals_bracket_the_means():
    summary = summarize(_per_shape())
    cl, ml = summary.iloc[0], summary.iloc[1]
    for metric in ("ICP", "IoU", "COV"):
        assert cl[f"{metric}_lo"] <= cl[metric] <= cl[f"{metric}_hi"]
        assert math.isnan(ml[f"{metric}_lo"]) and math.isnan(ml[f"{metric}_hi"])
    # IoU of symcl over s1, s2, s4 is 1.0, 0.5, 0.0: a resample can hold only s1
    assert cl["IoU_lo"] == 0.0 and cl["IoU_hi"] == 1.0


def test_table1_and_all_categories_layouts():
    from partsym.bench.tables import all_categories, table1

    chairs = _per_shape()
    tables = table1({"PSPSB": summarize(chairs), "PSB": summarize(chairs)})
    assert list(tables.columns) == ["PSPSB symcl", "PSPSB symml", "PSB symcl", "PSB symml"]
    assert list(tables.index[:4]) == ["ICP", "IoU", "COV", "#Models"]
    assert tables.loc["#Models", "PSB symcl"] == 3
    assert tables.loc["IoU", "PSPSB symcl"] == pytest.approx(0.5)
    # two categories: the chairs, and the same shapes again as "tables" with IoU halved
    other = chairs.assign(iou=chairs["iou"] / 2, sid=chairs["sid"] + "t")
    frame = all_categories({"PSB": {"chair": chairs, "table": other}})
    symcl = frame[frame["model"] == "symcl"].set_index("category")
    assert list(symcl.index) == ["chair", "table", "All (mean)", "All (pooled)"]
    assert symcl.loc["All (mean)", "IoU"] == pytest.approx((0.5 + 0.25) / 2)
    assert symcl.loc["All (mean)", "#Models"] == 6
    # pooled over the 8 shapes, 6 of them with predictions
    assert symcl.loc["All (pooled)", "IoU"] == pytest.approx((1.0 + 0.5 + 0.0 + 0.5 + 0.25 + 0.0) / 6)
    assert symcl.loc["All (pooled)", "n_shapes"] == 8
    assert symcl.loc["All (pooled)", "IoU_lo"] <= symcl.loc["All (pooled)", "IoU"]
    assert "group_recall" not in frame.columns
    # with the groups found counted (PSB), the pooled row pools them too
    counted = {c: f.assign(groups_found=np.minimum(f["n_gt"], 1)) for c, f in (("chair", chairs), ("table", other))}
    pooled = all_categories({"PSB": counted}).set_index(["model", "category"]).loc[("symcl", "All (pooled)")]
    both = pd.concat(counted.values())
    symcl_shapes = both[both["model"] == "symcl"]
    assert pooled["group_recall"] == pytest.approx(symcl_shapes["groups_found"].sum() / symcl_shapes["n_gt"].sum())
    assert pooled["n_groups"] == symcl_shapes["n_gt"].sum()


def test_writers_round_trip(tmp_path):
    per_shape = _per_shape()
    summary = summarize(per_shape)
    write_summary(summary, tmp_path / "pspsb_chair.csv")
    back = pd.read_csv(tmp_path / "pspsb_chair.csv")
    assert back.columns.tolist()[:8] == list(bench.SUMMARY_COLUMNS)
    assert back["#Models"].tolist() == [3, 0]
    write_per_shape(per_shape, tmp_path / "pspsb_chair.parquet", {"threshold": {"symcl": 0.1}})
    frame, params = read_per_shape(tmp_path / "pspsb_chair.parquet")
    assert params == {"threshold": {"symcl": 0.1}}
    pd.testing.assert_frame_equal(frame, per_shape)
    with pytest.raises(ValueError, match="lacks"):
        summarize(per_shape.drop(columns="cov"))


def test_sweep_takes_the_middle_of_a_plateau():
    shape = _calibration_shape({(0, 1): 0.01, (0, 2): 0.3, (1, 2): 0.3}, 3, [[0, 1]])
    threshold, _ = sweep_thresholds([shape], candidates=[0.02, 0.03, 0.04, 0.05, 0.5])
    assert threshold == 0.03


def test_the_report_says_when_it_is_smoke_size():
    from partsym.workflow.bench_jobs import _size_note

    def tables(**shapes):
        return {c: pd.DataFrame({"model": ["symcl"], "n_shapes": [n]}) for c, n in shapes.items()}

    assert "smoke-size" in _size_note(tables(Chair=2))
    assert "smoke-size" in _size_note(tables(Chair=24, Table=7))
    bench = _size_note(tables(Chair=24, Table=8, Lamp=9))
    assert "smoke-size" not in bench and "Chair 24, Table 8, Lamp 9" in bench
    assert _size_note({}) is None


def test_bootstrap_ratio_and_group_recall_columns():
    from partsym.bench.tables import GROUP_RECALL_COLUMNS, bootstrap_ratio

    assert bootstrap_ratio(np.full(5, 2.0), np.full(5, 4.0)) == (0.5, 0.5)
    assert all(math.isnan(v) for v in bootstrap_ratio(np.zeros(3), np.zeros(3)))
    # A binomial share: 300 of 400 single-group shapes; normal theory within 10 %.
    found = (np.arange(400) % 4 != 0).astype(float)
    lo, hi = bootstrap_ratio(found, np.ones(400))
    half = 1.96 * np.sqrt(0.75 * 0.25 / 400)
    assert lo < 0.75 < hi and (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    per_shape = _per_shape()
    per_shape["groups_found"] = np.minimum(per_shape["n_gt"], 1)
    summary = summarize(per_shape)
    assert list(summary.columns[-4:]) == list(GROUP_RECALL_COLUMNS)
    for _, row in summary.iterrows():
        shapes = per_shape[per_shape["model"] == row["model"]]
        assert row["n_groups"] == shapes["n_gt"].sum()
        assert row["group_recall"] == pytest.approx(shapes["groups_found"].sum() / shapes["n_gt"].sum())
        assert row["group_recall_lo"] <= row["group_recall"] <= row["group_recall_hi"]
    assert "group_recall" not in summarize(_per_shape()).columns
