"""``graspeval run``, ``sweep`` and ``tune``: the commands that run trials."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Container, Iterator
from pathlib import Path

from eval.cli.common import add_command, add_run_flags, out_folder, run_config


@contextlib.contextmanager
def _resumable(command: str, out: Path, kept: Path, *patterns: str) -> Iterator[None]:
    """Stopped (Ctrl-C, a crash) with rows kept in ``kept`` (files matching ``patterns``):
    says where they wait and how to resume from them."""
    try:
        yield
    except BaseException:
        if any(any(kept.glob(pattern)) for pattern in patterns):
            sys.stderr.write(
                f"graspeval {command}: the rows made so far are kept in {kept}; the same "
                f"command with --out {out} resumes from them\n"
            )
        raise


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from eval.execution.spawning import workers_ahead

    config = run_config(args)  # a bad flag is told before the 2 s of imports below
    out = out_folder(config, "")
    config = dataclasses.replace(config, out=str(out))
    # spawned first: the workers import what they need while this process imports the rest
    with workers_ahead([config]):
        from eval.results.files import (
            JOURNAL,
            RUN_FILES,
            RUN_STATE,
            clear_run,
            refuse_finished_run,
        )

        refuse_finished_run(out, args.overwrite)  # before any work, not after it
        if args.overwrite:  # the old run's rows, which this one would resume from
            clear_run(out, RUN_STATE)
        from eval.api import evaluate
        from eval.results import markdown

        with _resumable("run", out, out / JOURNAL, "*.parquet"):
            result = evaluate(config)
    result.write(out, args.overwrite)  # the old run stays until the new one is done
    print(markdown(result.summary).split("\n## Per ")[0])
    print(f"\nwrote {out}/: {', '.join(RUN_FILES)}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    base = run_config(args)  # as in run, before the imports
    from eval.execution.spawning import workers_ahead
    from eval.studies.grid import POINTS, parse_grid, points, unwritten

    grid = parse_grid(args.grid or [])
    out = out_folder(base, "sweep-")
    configs = points(base, grid)
    # as in run: the workers of the points yet to run import while this process does
    with workers_ahead([configs[number] for number in unwritten(configs, out)]):
        from eval.results import spread_markdown, sweep_markdown
        from eval.studies.sweep import run_sweep

        with _resumable("sweep", out, out / POINTS, "*.parquet", "*/journal/*.parquet"):
            frame = run_sweep(base, grid, out)
    swept = list(grid)
    spread = spread_markdown(frame, swept)
    table = f"{sweep_markdown(frame, swept)}\n## Spread over the sweep\n\n{spread}"
    (out / "summary.md").write_text(table)
    print(table)
    print(f"wrote {out}/: trials.parquet, points/, sweep.json, manifest.json, summary.md")
    return 0


def _tune(args: argparse.Namespace) -> int:
    base = run_config(args)  # as in run, before the imports
    from eval.results import counted_cell, params_text
    from eval.studies.tune import parse_space, tune

    spaces = parse_space(args.param or [])
    out = out_folder(base, "tune-")
    method = args.method or base.methods[0]
    best = tune(
        base,
        spaces,
        out,
        args.budget,
        method,
        args.storage,
        held_out=args.held_out,
        held_out_seed=args.held_out_seed,
        batch=args.batch,
    )
    print(
        f"best of {best['trials']} study trials (number {best['best_trial']}): "
        f"{params_text(best['params'])}, {method} {counted_cell(best['tuning'], best['value'])} "
        "on the tuning trials"
    )
    held = best.get("held_out")
    if held is not None:
        print(
            f"held out (seed {held['seed']}): the best {counted_cell(held['best'])}, the run's "
            f"own {params_text(held['own']['params'])} {counted_cell(held['own'])}; McNemar's "
            f"exact p {held['mcnemar_p']:.3g}"
        )
    print(f"wrote {out}/: best.json, study_trials.csv" + ("" if args.storage else ", study.db"))
    return 0


def add_parsers(commands: argparse._SubParsersAction, flags_for: Container[str]) -> None:
    """``run``, ``sweep`` and ``tune``; the flags of those in ``flags_for``."""
    run = add_command(
        commands,
        "run",
        _run,
        "run the paper's stability protocol and write the results",
        "Randomised grasp trials (the paper's protocol by default: 5 objects x 3 poses "
        "x 5 repetitions x 2 methods on the cpu backend); writes trials.parquet, summary.json, "
        "summary.md, failure_rates.png and .svg, and manifest.json.",
    )
    if "run" in flags_for:
        run.add_argument(
            "--overwrite",
            action="store_true",
            help="replace the run already in --out (its files, report and show/ sheets); "
            "without it such a folder is refused",
        )
        add_run_flags(run, "run parameters")
    sweep = add_command(
        commands,
        "sweep",
        _sweep,
        "run the protocol at every point of a grid of run fields, resumably",
        "Every combination of the --grid values, each on the same randomised "
        "trials; re-running with the same --out resumes where it stopped.",
    )
    if "sweep" in flags_for:
        sweep.add_argument(
            "--grid",
            action="append",
            metavar="NAME=V1,V2,...",
            help="a run field and its values (repeat for more fields), e.g. --grid h=0.2,0.25",
        )
        add_run_flags(sweep, "run parameters (the base of every point)")
    tune = add_command(
        commands,
        "tune",
        _tune,
        "Optuna study over run fields maximising a method's success rate (resumable)",
        "Each study trial runs the protocol on the same randomised trials with one "
        "parameter set; the study lives in OUT/study.db (or --storage) and resumes.",
    )
    if "tune" in flags_for:
        _tune_flags(tune)


def _tune_flags(tune: argparse.ArgumentParser) -> None:
    tune.add_argument(
        "--param",
        action="append",
        metavar="NAME=LO:HI|A,B",
        help="a tuned run field: a range (float/int) or choices; repeat for more",
    )
    tune.add_argument("--budget", type=int, default=20, help="study trials in all (default: 20)")
    tune.add_argument(
        "--batch",
        type=int,
        default=1,
        metavar="K",
        help="study trials asked of the sampler together and run together, as a sweep's points "
        "are: one set of workers, each view drawn and analysed once, on MJX one pool of worlds "
        "(default: 1)",
    )
    tune.add_argument("--method", default=None, help="method to maximise (default: the first)")
    tune.add_argument("--storage", default=None, help="Optuna storage URL (default: SQLite in OUT)")
    tune.add_argument(
        "--held-out",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="then run the best parameters and the run's own values on held-out trials (the "
        "same objects, poses and repetitions drawn from --held-out-seed) and compare them "
        "paired: the best of many noisy rates is optimistic (default: on)",
    )
    tune.add_argument(
        "--held-out-seed",
        type=int,
        default=None,
        metavar="N",
        help="the seed the held-out trials are drawn from; not another study's --seed, whose "
        "trials tuned it (default: --seed + 1)",
    )
    add_run_flags(tune, "run parameters (fixed for every study trial)")
