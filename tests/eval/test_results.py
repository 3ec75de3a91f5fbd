"""The fidelity table, the paired tests, the paper beside ours and a sweep's spread, on hand-built
rows with known counts."""

from __future__ import annotations

import os
import stat

import pandas as pd
import pytest

from eval.results import fidelity, markdown, spread_markdown, summarise
from eval.results.stats import fisher_p


def _rows(cells: list[tuple[str, int, str, str, list[str]]]) -> pd.DataFrame:
    """Rows from (object, pose, resting, method, outcomes) cells, one row per outcome."""
    rows = []
    for name, pose, resting, method, outcomes in cells:
        for i, outcome in enumerate(outcomes):
            rows.append({"trial": len(rows), "object": name, "pose": pose, "rep": i,
                         "resting": resting, "method": method, "grasp_kind": "top",
                         "outcome": outcome, "seed": 0})  # fmt: skip
    return pd.DataFrame(rows)


FRAME = _rows([
    ("tube", 1, "standing", "suzuki", ["failed_attempt"] * 4 + ["success"]),
    ("tube", 1, "standing", "denoun", ["success"] * 4 + ["dropped"]),
    ("gloves", 0, "flat", "denoun", ["success"] * 5),
    ("tube", 0, "lying", "suzuki", ["success", "unstable", "dropped", "failed_attempt"]),
])  # fmt: skip


def test_each_cell_is_held_to_the_papers_account():
    cells = {(c["object"], c["pose"], c["method"]): c for c in fidelity(FRAME)}
    assert len(cells) == 4
    standing = cells[("tube", 1, "suzuki")]
    assert (standing["successes"], standing["n"], standing["agrees"]) == (1, 5, True)  # 20 % < 50
    assert standing["failures"] == {"failed_attempt": 4}
    assert cells[("tube", 1, "denoun")]["agrees"]  # 80 % >= 80 %
    assert not cells[("gloves", 0, "denoun")]["agrees"]  # the paper's gloves fail at times
    assert not cells[("tube", 0, "suzuki")]["agrees"]  # 25 % under 50 %
    text = markdown(summarise(FRAME))
    assert "2 of 4 cells meet the paper's account." in text
    assert "| gloves/0 | flat | denoun |" in text


def test_the_paper_is_held_to_its_own_objects_alone():
    others = _rows([
        ("random_000", 0, "flat", "denoun", ["failed_attempt"] * 2),
        ("/data/mug.obj#scale=0.01", 0, "standing", "suzuki", ["success"] * 2),
        ("tube#friction=0.3", 0, "standing", "suzuki", ["success"] * 2),
    ])  # fmt: skip
    assert [(c["object"], c["agrees"]) for c in fidelity(others)] == [("tube#friction=0.3", False)]
    assert fidelity(others[others["object"] != "tube#friction=0.3"]) == []
    assert "Fidelity" not in markdown(summarise(others.iloc[:4]))


def test_rows_without_resting_kinds_have_no_fidelity_table():
    assert fidelity(FRAME.drop(columns="resting")) == []
    assert "Fidelity" not in markdown(summarise(FRAME.drop(columns="resting")))


def test_the_spread_names_each_methods_extremes_and_the_points_where_the_ranking_flips():
    points = []
    for point, (scale, a_wins, b_wins) in enumerate([(0.3, 1, 2), (0.6, 3, 2), (1.0, 4, 1)]):
        for method, wins in (("denoun", a_wins), ("suzuki", b_wins)):
            outcomes = ["success"] * wins + ["dropped"] * (5 - wins)
            points.append(
                _rows([("tube", 0, "lying", method, outcomes)]).assign(
                    point=point, friction_scale=scale
                )
            )
    text = spread_markdown(pd.concat(points, ignore_index=True), ["friction_scale"])
    # denoun: trial 0 succeeds at 0.3, trials 0-3 at 1.0: 3 discordant pairs, all one way,
    # p = 2 x 0.5^3 = 0.25; three pairs of points, so 0.75 at most over them
    assert (
        "| denoun | 20.0% [4–62] | friction_scale=0.3 | 80.0% [38–96] | friction_scale=1.0 | "
        "0.25 (0.75 over 3) |" in text
    )
    # suzuki: trial 0 alone at 1.0 (the lowest), trials 0-1 at 0.3 and 0.6 (the first highest)
    assert (
        "| suzuki | 20.0% [4–62] | friction_scale=1.0 | 40.0% [12–77] | friction_scale=0.3 | "
        "1 (1 over 3) |" in text
    )
    assert "Ranking denoun > suzuki (by success) at 2 of 3 points." in text
    assert "Elsewhere: suzuki > denoun at friction_scale=0.3." in text


def test_a_tie_is_ranked_as_one():
    frame = pd.concat(
        [
            _rows([("tube", 0, "lying", method, ["success", "dropped"])]).assign(point=0, h=0.2)
            for method in ("denoun", "suzuki")
        ],
        ignore_index=True,
    )
    text = spread_markdown(frame, ["h"])
    assert "Ranking denoun = suzuki (by success) at 1 of 1 points." in text
    # one rate at every point: no extremes to name or test
    assert (
        "| denoun | 50.0% [9–91] | every point (1) | 50.0% [9–91] | every point (1) | – |" in text
    )


def test_the_spread_of_one_method_has_no_ranking():
    frame = _rows([("tube", 0, "lying", "denoun", ["success"])]).assign(point=0, h=0.2)
    assert "Ranking" not in spread_markdown(frame, ["h"])


def test_a_sweep_over_the_methods_ranks_only_where_several_ran():
    # --grid 'methods=denoun;denoun,suzuki': suzuki at the second point alone
    grid = [(0, "denoun", ["success", "dropped"]), (1, "denoun", ["success", "success"]),
            (1, "suzuki", ["dropped", "dropped"])]  # fmt: skip
    frame = pd.concat(
        [
            _rows([("tube", 0, "lying", method, outcomes)]).assign(point=point, methods=method)
            for point, method, outcomes in grid
        ],
        ignore_index=True,
    )
    text = spread_markdown(frame, ["methods"])
    assert (
        "| suzuki | 0.0% [0–66] | its 1 of 2 points | 0.0% [0–66] | its 1 of 2 points | – |" in text
    )
    assert "Ranking denoun > suzuki (by success) at 1 of 1 points." in text
    alone = frame[frame["point"] == 0].assign(point=0)
    others = frame[frame["method"] == "suzuki"].assign(point=1)
    assert "Ranking" not in spread_markdown(pd.concat([alone, others]), ["methods"])


def test_a_sweep_over_the_objects_tests_its_extremes_as_independent_samples():
    # --grid 'objects=tube;gloves': trial 0 is the tube at one point, the gloves at the other,
    # so pairing by trial (McNemar: 4 discordant trials, p = 2 x 0.5^4 = 0.125) would be wrong
    cells = [(0, "tube", ["success"] * 4 + ["dropped"]), (1, "gloves", ["dropped"] * 5)]
    frame = pd.concat(
        [
            _rows([(name, 0, "lying", "denoun", outcomes)]).assign(point=point, objects=name)
            for point, name, outcomes in cells
        ],
        ignore_index=True,
    )
    text = spread_markdown(frame, ["objects"])
    # Fisher's exact test of 4/5 against 0/5: 2 x C(5,4) C(5,0) / C(10,4) = 2 x 5 / 210
    assert "| objects=gloves | 80.0% [38–96] | objects=tube | 0.0476 (0.0476 over 1) |" in text
    assert "Fisher's exact test of the highest point against the lowest, as independent" in text
    assert "paired p" not in text
    assert "| paired p |" in spread_markdown(frame.assign(h=frame["point"]), ["h"])


def test_written_files_get_the_umask_mode_not_0600(tmp_path, monkeypatch):
    from eval.results import files

    monkeypatch.setattr(files, "_UMASK", None)  # read this test's umask, not a cached one
    old = os.umask(0o022)
    try:
        files.write_atomic(tmp_path / "a.json", lambda p: p.write_text("{}"))
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o644


def test_failure_lines_draw_when_every_point_succeeds():
    from eval.reports.report import line_plots

    frame = pd.concat(
        [_rows([("tube", 0, "lying", "denoun", ["success"] * 3)]).assign(point=p, h=h)
         for p, h in enumerate((0.15, 0.22))],
        ignore_index=True,
    )  # fmt: skip
    # 0 of 3 failed: the Wilson lower bound sits a rounding error above the rate
    assert set(line_plots(frame, ["h"])) == {"failure_vs_h"}


def _paired(outcomes: dict[str, list[str]]) -> pd.DataFrame:
    """Each method's outcome on the same trials 0, 1, ... (as a run's rows are)."""
    rows = [
        {"trial": trial, "object": "tube", "pose": 0, "rep": trial, "method": method,
         "grasp_kind": "top", "outcome": outcome, "seed": trial}
        for method, column in outcomes.items()
        for trial, outcome in enumerate(column)
    ]  # fmt: skip
    return pd.DataFrame(rows)


def test_methods_on_the_same_trials_are_tested_as_pairs():
    frame = _paired({
        "denoun": ["failed_attempt"] + ["success"] * 9,
        "suzuki": ["failed_attempt"] * 7 + ["success"] * 3,
    })  # fmt: skip
    summary = summarise(frame)
    paired = summary["mcnemar"]["denoun vs suzuki"]["any failure"]
    # trial 0 failed for both (concordant); trials 1-6 only for suzuki: 2 * P(X <= 0 | n = 6)
    assert (paired["only_a"], paired["only_b"], paired["pairs"]) == (0, 6, 10)
    assert paired["p"] == pytest.approx(2 / 64)
    # Fisher on the same counts as if independent: 1/10 against 7/10 failures
    assert summary["fisher"]["denoun vs suzuki"]["any failure"] == pytest.approx(
        fisher_p(1, 10, 7, 10)
    )
    text = markdown(summary)
    assert "| denoun vs suzuki | 0.0312 (0 / 6) | 1 (0 / 0) | 1 (0 / 0) | 0.0312 (0 / 6) |" in text
    assert text.index("McNemar") < text.index("Fisher's exact test (two-sided p), for comparison")


def test_the_papers_rows_sit_beside_ours_with_n_and_intervals():
    summary = summarise(_paired({"denoun": ["success"] * 4, "suzuki": ["success"] * 4}))
    # ours 4 of 4 against the paper's 71 of 75 (3 + 0 + 1 failures of 75), as independent samples
    assert summary["vs_paper"]["denoun"]["success"] == pytest.approx(fisher_p(4, 4, 71, 75))
    assert summary["vs_paper"]["suzuki"]["failed attempt"] == pytest.approx(fisher_p(0, 4, 17, 75))
    text = markdown(summary)
    lines = text.splitlines()
    paper = lines.index("| denoun | the paper | 75 | 4.0% [1–11] | 0.0% [0–5] | 1.3% [0–7] | "
                        "94.7% [87–98] |")  # fmt: skip
    assert lines[paper + 1].startswith("| denoun | ours | 4 | 0.0% [")
    assert lines[paper + 2].startswith("| suzuki | the paper | 75 | 22.7% [15–33] | 6.7% [")
    assert lines[paper + 3].startswith("| suzuki | ours | 4 |")


def test_objects_are_listed_with_their_shape_worst_first():
    frame = _paired({"denoun": ["success", "success", "dropped", "success"]})
    frame["object"] = ["tube", "tube", "gloves", "gloves"]
    shapes = {"tube": (0.2, 0.75, 0.0, 0.23, 8, 0.04), "gloves": (0.25, 0.52, 0.75, None, 2, 0.2)}
    for i, name in enumerate(("size", "elongation", "flatness", "convexity", "hulls", "mass")):
        frame[f"object_{name}"] = [shapes[o][i] for o in frame["object"]]
    summary = summarise(frame)
    assert summary["objects"]["gloves"]["shape"]["convexity"] is None
    assert summary["objects"]["tube"]["success"]["denoun"]["count"] == 2
    lines = markdown(summary).splitlines()
    rows = [line for line in lines if line.startswith(("| gloves | 0.250", "| tube | 0.200"))]
    assert rows[0].startswith("| gloves | 0.250 | 0.52 | 0.75 | – | 2 | 0.200 | 50.0% [")
    assert rows[1].startswith("| tube | 0.200 | 0.75 | 0.00 | 0.23 | 8 | 0.040 | 100.0% [")


def test_the_objects_the_methods_disagree_on_most_come_first():
    frame = _paired({
        "denoun": ["success", "success", "success", "dropped"],
        "suzuki": ["dropped", "dropped", "success", "dropped"],
    })  # fmt: skip
    frame["object"] = ["tube", "tube", "gloves", "gloves"] * 2
    for name in ("size", "elongation", "flatness", "convexity", "hulls", "mass"):
        frame[f"object_{name}"] = 1.0
    lines = markdown(summarise(frame)).splitlines()
    start = lines.index("Where denoun and suzuki differ most:")
    # tube: 2/2 against 0/2 (a gap of 1); gloves: 1/2 against 1/2, no gap: not listed
    assert lines[start + 4].startswith("| tube | 100.0% [") and "| 0.0% [" in lines[start + 4]
    assert not lines[start + 5].startswith("| gloves")
    frame.loc[frame["object"] == "tube", "outcome"] = "dropped"  # now equal on both objects
    lines = markdown(summarise(frame)).splitlines()
    assert "denoun and suzuki succeed equally often on every object." in lines
    assert "Where denoun and suzuki differ most:" not in lines


def test_a_swept_fields_line_plot_has_its_unit_its_n_and_a_numeric_axis():
    from eval.reports.report import line_plots

    rows = [{"point": point, "h": h, "method": method, "outcome": "success", "crop_z_max": 0.5}
            for point, h in enumerate((0.2, 0.3)) for method in ("denoun", "suzuki")
            for _ in range(3)]  # fmt: skip
    svg = line_plots(pd.DataFrame(rows), ["h", "crop_z_max"])["failure_vs_h"]["svg"].decode()
    assert "h (m)" in svg and "failure rate (%)" in svg and "n = 3 trials" in svg
    assert "pooled over crop_z_max" in svg  # the other swept field, said
    assert ">0.24<" in svg  # a tick between the two values: the axis is numeric, not categorical


def test_pooled_shape_bins_sum_their_objects_trials():
    from eval.reports.shapes import FEATURE_BINS, _pooled_bins
    from eval.results.stats import wilson_interval
    from eval.results.summary import rate_entry

    # 16 objects of sizes 1 to 16, object k with k % 3 successes in 4 trials
    points = [(float(k), rate_entry(k % 3, 4)) for k in range(16, 0, -1)]
    x, rate, bounds = _pooled_bins(points)
    assert FEATURE_BINS == 8 and x == [1.5 + 2 * b for b in range(8)]  # pairs of objects
    hits = [(k % 3) + ((k + 1) % 3) for k in range(1, 17, 2)]
    assert rate == [100 * h / 8 for h in hits]
    assert bounds[0] == list(wilson_interval(hits[0], 8))
    same = [(8.0, rate_entry(1, 2)) for _ in range(30)]  # one value: one bin of all
    assert _pooled_bins(same) == ([8.0], [50.0], [list(wilson_interval(30, 60))])
