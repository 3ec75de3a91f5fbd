"""graspeval compare on hand-built runs whose plans, outcomes and rates are known."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from eval.cli import EXIT_USER_ERROR, main
from eval.reports.compare import compare_runs

NONE = math.nan


def _write(folder: Path, rows: list[tuple]) -> Path:
    """rows: (trial, method, outcome, grasp_kind, grasp_x); the other grasp fields fixed."""
    frame = pd.DataFrame(rows, columns=["trial", "method", "outcome", "grasp_kind", "grasp_x"])
    frame["object"] = "tube"
    no_grasp = frame["grasp_kind"].isna()
    for column in ("grasp_y", "grasp_z", "theta_x", "theta_y", "theta_z", "width"):
        frame[column] = 0.05
        frame.loc[no_grasp, column] = NONE
    folder.mkdir()
    frame.to_parquet(folder / "trials.parquet")
    return folder


@pytest.fixture
def runs(tmp_path: Path) -> tuple[Path, Path]:
    reference = _write(
        tmp_path / "a",
        [
            (0, "denoun", "success", "top", 0.1),
            (1, "denoun", "success", "top", 0.1),
            (2, "denoun", "dropped", "side", 0.2),
            (3, "denoun", "no_grasp", None, NONE),
            *[(t, "suzuki", "success", "top", 0.3) for t in range(3)],
        ],
    )
    other = _write(
        tmp_path / "b",
        [
            (0, "denoun", "success", "top", 0.1),
            (1, "denoun", "dropped", "top", 0.1),  # same grasp, physics differs
            (2, "denoun", "success", "side", 0.201),  # a grasp 1 mm away
            (3, "denoun", "no_grasp", None, NONE),
            *[(t, "suzuki", "dropped", "top", 0.3) for t in range(3)],
            (9, "suzuki", "success", "top", 0.3),  # only in B
        ],
    )
    return reference, other


def test_rows_are_matched_by_trial_and_method_and_plans_told_apart(runs):
    comparison = compare_runs(*runs)
    assert comparison["rows"] == 7
    assert (comparison["only_in_a"], comparison["only_in_b"]) == (0, 1)
    assert comparison["same_plan"] == 6  # all but trial 2's moved grasp; no grasp equals no grasp
    assert comparison["same_outcome"] == 2  # trials 0 and 3 of denoun
    assert comparison["same_outcome_of_same_plan"] == 2
    assert comparison["changes"] == {"success -> dropped": 4, "dropped -> success": 1}


def test_success_rates_and_fisher_p_per_method_and_object(runs):
    comparison = compare_runs(*runs)
    denoun = comparison["per_method"]["denoun"]
    assert (denoun["n"], denoun["a"]["count"], denoun["b"]["count"]) == (4, 2, 2)
    assert denoun["fisher_p"] == pytest.approx(1.0)
    # 3 of 3 against 0 of 3: two-sided hypergeometric p = 2 / C(6, 3) = 0.1
    suzuki = comparison["per_object"]["tube/suzuki"]
    assert (suzuki["a"]["rate"], suzuki["b"]["rate"]) == (1.0, 0.0)
    assert suzuki["fisher_p"] == pytest.approx(0.1)


def test_cli_prints_the_table_and_writes_json(runs, tmp_path, capsys):
    out = tmp_path / "comparison.json"
    assert main(["compare", str(runs[0]), str(runs[1]), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "same grasp: 6 of 7" in printed
    assert "| tube/suzuki | 3 | 100.0% [44–100] | 0.0% [0–56] | 0.1 |" in printed
    assert out.is_file()


def test_a_folder_without_a_run_is_a_one_line_error(runs, tmp_path, capsys):
    assert main(["compare", str(runs[0]), str(tmp_path)]) == EXIT_USER_ERROR
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "no trials.parquet" in error
