"""The fidelity table and a sweep's spread, on hand-built rows with known counts."""

from __future__ import annotations

import os
import stat

import pandas as pd

from eval.results import fidelity, markdown, spread_markdown, summarise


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
    assert (
        "| denoun | 20.0% [4–62] | friction_scale=0.3 | 80.0% [38–96] | friction_scale=1.0 |"
        in (text)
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
    assert "Ranking denoun = suzuki (by success) at 1 of 1 points." in spread_markdown(frame, ["h"])


def test_the_spread_of_one_method_has_no_ranking():
    frame = _rows([("tube", 0, "lying", "denoun", ["success"])]).assign(point=0, h=0.2)
    assert "Ranking" not in spread_markdown(frame, ["h"])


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
