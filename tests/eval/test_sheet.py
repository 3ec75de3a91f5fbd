"""The trial sheet (eval/reports/sheet.py) says why a trial had no grasp."""

from __future__ import annotations

import numpy as np

from eval.reports.sheet import write_sheet
from eval.reports.show import Replay


def test_a_sheet_without_a_grasp_gives_the_planners_reason(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to read it back
    reason = "the largest cluster above the plane has 26 points (at least 30 needed)"
    frame = np.zeros((36, 48, 3), dtype=np.uint8)
    result = Replay(
        frames=[frame],
        keyframes={"start": frame},
        depth=np.ones((42, 51)),
        object_points=None,
        grasp=None,
        outcome="no_grasp",
        replayed="no_grasp",
        label="tube, pose 1 (standing), denoun, trial 5",
        detail=reason,
    )
    path = write_sheet(result, tmp_path / "sheet.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    (figure,) = figures
    cloud = figure.axes[1]  # after the depth view (colour bars come last)
    assert cloud.get_title() == "no grasp"
    shown = " ".join(text.get_text() for text in cloud.texts).replace("\n", " ")
    assert shown == reason
