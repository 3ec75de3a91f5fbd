"""``graspeval report``, ``compare`` and ``show``: the commands that read results back."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Container
from pathlib import Path

from eval.cli.common import UserError, add_command, writable_folder


def _report(args: argparse.Namespace) -> int:
    from eval.reports.report import build_report

    if args.worst < 0:
        raise UserError(f"--worst must be 0 or more (got {args.worst})")
    md_path, html_path = build_report(Path(args.folder), args.worst)
    print(f"wrote {md_path} and {html_path}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from eval.reports.compare import compare_runs, markdown

    comparison = compare_runs(Path(args.a), Path(args.b))
    print(markdown(comparison), end="")
    if args.json:
        from eval.results.files import file_in_the_way

        file = file_in_the_way(Path(args.json).parent)
        if file is not None:  # mkdir would say only "File exists"
            raise UserError(f"--json {args.json}: {file} is a file, not a folder")
        try:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(comparison, indent=1))
        except OSError as error:  # the comparison is printed already: only the file is lost
            raise UserError(f"--json {args.json}: cannot write it ({error.strerror})") from None
        print(f"wrote {args.json}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from eval.reports.sheet import write_sheet, write_video
    from eval.reports.show import export_trial, replay, trial_stem, view_live
    from eval.results.files import file_safe

    folder = Path(args.folder)
    if args.export:
        export = writable_folder(Path(args.export), "--export")
        path = export_trial(folder, args.trial, args.method, export, args.point)
        print(f"wrote {path}")
        return 0
    if args.viewer:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UserError("--viewer needs a display; this machine has none (drop --viewer)")
        view_live(folder, args.trial, args.method, args.point)
        return 0
    if args.fps < 1:
        raise UserError(f"--fps must be at least 1 (got {args.fps})")
    result = replay(folder, args.trial, args.method, args.fps, args.point)
    stem = file_safe(trial_stem(args.trial, args.method or "", args.point))  # a plug-in: a:b.c
    video = write_video(result.frames, folder / "show" / f"{stem}.{args.format}", args.fps)
    sheet = write_sheet(result, folder / "show" / f"{stem}.png")
    if result.replayed != result.outcome:  # a marginal trial, or a replay that is not the run
        said = f"the replay ends {result.replayed}, the run recorded {result.outcome}"
        sys.stderr.write(f"graspeval show: {said}\n")
    print(f"{result.outcome}: wrote {video} ({len(result.frames)} frames) and {sheet}")
    return 0


def add_parsers(commands: argparse._SubParsersAction, flags_for: Container[str]) -> None:
    """``report``, ``compare`` and ``show``; the flags of those in ``flags_for``."""
    report = add_command(
        commands,
        "report",
        _report,
        "Markdown and self-contained HTML report of a run, sweep or tune folder",
        "Writes DIR/report.md (figures as PNG and SVG beside it) and a "
        "self-contained DIR/report.html: ours beside the paper's table, paired tests, per "
        "object and pose; for a sweep each point apart, the spread and the figures over the "
        "swept fields; for a study its trials ranked, the held-out check and success against "
        "each tuned field; the trial sheets graspeval show wrote.",
    )
    if "report" in flags_for:
        report.add_argument("folder", help="a folder written by graspeval run, sweep or tune")
        report.add_argument(
            "--worst",
            type=int,
            default=3,
            help="a run over several objects: replay one failed trial of each method's N "
            "worst objects into DIR/worst/ (0: none; default: 3)",
        )
    compare = add_command(
        commands,
        "compare",
        _compare,
        "two runs of the same trials row by row: same grasp, same outcome, success rates",
        "Compares run B with run A (the reference) trial by trial: the runs must "
        "be of the same trials (their configs may differ only in the backend and the machine "
        "fields), or two sweeps of one grid, compared point by point. Prints how many trials "
        "kept their grasp and outcome, which outcomes changed, and each method's and object's "
        "success in both with McNemar's paired test.",
    )
    if "compare" in flags_for:
        compare.add_argument("a", help="the reference run's folder (e.g. the cpu backend's)")
        compare.add_argument("b", help="the run compared with it (e.g. the mjx backend's)")
        compare.add_argument("--json", default=None, help="also write the comparison to this file")
    show = add_command(
        commands,
        "show",
        _show,
        "replay one trial of a run as a video and a PNG sheet",
        "Rebuilds a recorded trial from the run's manifest and row and simulates "
        "it again: a video and a sheet (the depth view, the object's cloud with the recorded "
        "grasp, the scene at every checkpoint) under DIR/show/, the camera following the "
        "object and the gripper.",
    )
    if "show" in flags_for:
        _show_flags(show)


def _show_flags(show: argparse.ArgumentParser) -> None:
    show.add_argument("folder", help="a folder written by graspeval run or sweep")
    show.add_argument("--trial", type=int, required=True, help="trial number (column 'trial')")
    show.add_argument(
        "--point", type=int, default=None, help="a sweep's point (column 'point'; its number)"
    )
    show.add_argument("--method", default=None, help="which method's row (default: the first)")
    show.add_argument(
        "--format", choices=("mp4", "gif"), default="mp4", help="video format (default: mp4)"
    )
    show.add_argument(
        "--fps",
        type=int,
        default=25,
        help="video frames per simulated second (default: 25; fewer: a smaller file)",
    )
    show.add_argument("--viewer", action="store_true", help="replay in mujoco.viewer instead")
    show.add_argument(
        "--export",
        metavar="DIR",
        default=None,
        help="write the trial's whole cell as MJCF (its initial state the keyframe 'initial') "
        "into DIR instead of replaying it",
    )
