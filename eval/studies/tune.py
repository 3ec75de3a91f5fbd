"""``graspeval tune``: an Optuna study over run fields that maximises a method's success rate.

Every study trial evaluates one parameter set on the same randomised grasp trials (the run's
seed fixes them). Storage is SQLite in the output folder unless a database URL is given (so
several machines can share a study); re-running resumes it, up to the trial budget.

The best of many noisy rates is an optimistic estimate of its own (the winner's curse): so the
best parameters and the run's own values are then both evaluated on held-out trials (the same
objects, poses and repetitions drawn from another seed, the next by default), and compared
there, paired.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

from eval import configargs
from eval.config import MACHINE_FIELDS, TRIAL_FIELDS, RunConfig, RunConfigError, changed_fields
from eval.progress import progress
from eval.results.files import refuse_other_kind, unclaimed_on_failure
from eval.results.stats import mcnemar_p
from eval.results.summary import rate_entry
from eval.trial.protocol import ProtocolConfig


@dataclasses.dataclass(frozen=True)
class SearchSpace:
    """One tuned field: a float or int range ``lo:hi`` (ints for an int field), or a list of
    choices."""

    name: str
    low: float | int | None = None
    high: float | int | None = None
    choices: tuple = ()


def parse_space(items: list[str]) -> list[SearchSpace]:
    """``NAME=LO:HI`` or ``NAME=A,B,C`` strings to search spaces, checked against the fields."""
    hints = configargs.field_types(RunConfig)
    # the study's method is its own flag; the objects, poses, repetitions and seed fix the
    # trials it compares on (more repetitions are more trials, not a better grasp)
    untunable = (*MACHINE_FIELDS, *TRIAL_FIELDS, "backend", "methods")
    # Optuna draws one number or word a parameter; camera_jitter's MM,DEG is two (sweep it).
    tunable = [n for n in hints if n not in untunable and not configargs.takes_several(hints[n])]
    spaces: dict[str, SearchSpace] = {}
    for item in items:
        name, spec = configargs.assignment(item, "--param", "NAME=LO:HI or NAME=A,B,C")
        if name in hints and configargs.takes_several(hints[name]) and name not in untunable:
            raise RunConfigError(
                f"--param {name}: a field of several values cannot be tuned (Optuna draws one "
                f"value a parameter); sweep it: sweep --grid '{name}=A,B;C,D'"
            )
        if name in TRIAL_FIELDS:
            raise RunConfigError(
                f"--param {name}: it sets the trials every study trial is compared on; give it "
                f"as --{name.replace('_', '-')} (sweep it to see its effect)"
            )
        if name not in tunable:
            hint = configargs.did_you_mean(name, tunable) or f"; one of {', '.join(tunable)}"
            raise RunConfigError(f"--param {name!r}: not a tunable run field{hint}")
        if name in spaces:
            raise RunConfigError(f"--param {name!r} given twice")
        spaces[name] = (
            _range(name, spec, hints[name]) if ":" in spec else _choices(name, spec, hints[name])
        )
    if not spaces:
        raise RunConfigError("give at least one --param NAME=LO:HI or NAME=A,B,C")
    return list(spaces.values())


def _range(name: str, spec: str, kind: object) -> SearchSpace:
    number = next((k for k in (int, float) if kind is k or kind == k | None), None)
    if number is None:
        raise RunConfigError(
            f"--param {name}: a range LO:HI needs a number field; give choices {name}=A,B,..."
        )
    low, high = (configargs.parse_value(v, number, name) for v in spec.split(":", 1))
    if not low < high:
        raise RunConfigError(f"--param {name}: low {low} must be below high {high}")
    return SearchSpace(name, low, high)


def _choices(name: str, spec: str, kind: object) -> SearchSpace:
    values = tuple(configargs.parse_value(v, kind, name) for v in configargs.split_items(spec))
    if len(set(values)) < len(values):
        raise RunConfigError(f"--param {name}: a choice given twice in {spec!r}")
    return SearchSpace(name, choices=values)


def check_space(base: RunConfig, spaces: list[SearchSpace]) -> None:
    """Refuses a space whose bounds or choices make a bad run, before the study starts.

    Raises:
        RunConfigError, GraspError, ObjectError: the value at fault named.
    """
    for space in spaces:
        for value in space.choices or (space.low, space.high):
            dataclasses.replace(base, **{space.name: value}).check_planner_fields()


def _claim(study, base: RunConfig, spaces: list[SearchSpace], method: str) -> None:
    """Records what the study is, or refuses a stored study that is something else."""
    described = json.loads(json.dumps({
        "config": base.identity(), "method": method,
        "spaces": [dataclasses.asdict(space) for space in spaces],
    }))  # fmt: skip
    stored = study.user_attrs.get("graspeval")
    if stored is None:
        study.set_user_attr("graspeval", described)
    elif stored != described:
        raise RunConfigError(
            f"the storage holds another study ({_differences(stored, described)}); use a new "
            "--out (or --storage), or that study's own command to resume it"
        )


def _differences(stored: dict, described: dict) -> str:
    """How the study in the storage (``_claim``'s record) differs from the one asked for."""
    if stored.get("method") != described["method"]:
        return f"of method {stored.get('method')}, not {described['method']}"
    before, now = (" ".join(map(_space_text, d.get("spaces") or [])) for d in (stored, described))
    if before != now:
        return f"its search space {before}, not {now}"
    changed = changed_fields(stored.get("config") or {}, described["config"])
    return f"its run fields differ in {', '.join(changed)}"


def _space_text(space: dict) -> str:
    """A search space as ``--param`` writes it: ``h=0.2:0.3`` or ``axis_rule=results,literal``."""
    if space.get("choices"):
        return f"{space['name']}={','.join(map(configargs.format_value, space['choices']))}"
    return f"{space['name']}={space['low']}:{space['high']}"


def tune(
    base: RunConfig,
    spaces: list[SearchSpace],
    out: Path,
    budget: int,
    method: str,
    storage: str | None = None,
    study_name: str = "graspeval",
    protocol: ProtocolConfig | None = None,
    held_out: bool = True,
    held_out_seed: int | None = None,
    batch: int = 1,
) -> dict:
    """Runs study trials until ``budget`` of them are complete, ``batch`` at a time (asked of
    the sampler together and run together: see ``_evaluate``), then (``held_out``) the best
    parameters and the run's own values on held-out trials drawn from ``held_out_seed``
    (default: the run's seed + 1); returns what ``best.json`` holds.

    Raises:
        RunConfigError: a budget or batch under 1, a held-out seed that is negative or the run's own
            (its trials are the tuning ones), a storage that cannot be opened, or a study of
            another config, search space or method in that storage (resuming it would mix two
            studies' trials).
    """
    if budget < 1:
        raise RunConfigError(f"--budget must be at least 1 study trial, got {budget}")
    if batch < 1:
        raise RunConfigError(f"--batch must be at least 1 study trial, got {batch}")
    held_out_seed = base.seed + 1 if held_out_seed is None else held_out_seed
    if held_out_seed < 0 or held_out_seed == base.seed:
        raise RunConfigError(
            f"--held-out-seed must be 0 or more and not the run's --seed {base.seed} (its "
            f"trials are the tuning ones), got {held_out_seed}"
        )
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    from graspgen.planners import failure_line

    if method not in base.methods:
        raise RunConfigError(f"--method {method!r} is not among --methods {base.methods}")
    check_space(base, spaces)
    refuse_other_kind(out, "study")
    # Optuna's own log lines (a study created in its storage, a trial told twice) would break
    # into the progress bars; a failed study trial reaches the user as the run's one line (or a
    # bug's traceback), told to the study without one (ask and tell log no failure).
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with unclaimed_on_failure(out, ("study.db",), kept=lambda: False):  # opened, not run
        out.mkdir(parents=True, exist_ok=True)
        url = storage or f"sqlite:///{(out / 'study.db').resolve()}"
        # asked several at once, the sampler counts the ones still running as middling results,
        # so a batch's parameter sets spread rather than pile up (an "experimental" argument
        # since Optuna 2.8, its interface unchanged in the range pinned)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler = optuna.samplers.TPESampler(seed=base.seed, constant_liar=batch > 1)
        try:
            study = optuna.create_study(
                study_name=study_name,
                storage=url,
                direction="maximize",
                load_if_exists=True,
                sampler=sampler,
            )
        except (SQLAlchemyError, ImportError) as error:  # a bad URL, a missing driver, a
            reason = failure_line(error)  # damaged file
            raise RunConfigError(f"study storage {url}: cannot be opened ({reason})") from None
        _claim(study, base, spaces, method)

    done = sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    with progress(total=budget, desc="study trials", unit="trial") as bar:
        bar.update(done)
        while done < budget:
            asked = [study.ask() for _ in range(min(batch, budget - done))]
            configs = [
                dataclasses.replace(base, methods=(method,), **_suggest(trial, spaces))
                for trial in asked
            ]
            try:
                results = _evaluate(configs, protocol)
            except BaseException:  # stopped or failed: no value to tell, the study goes on later
                for trial in asked:
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
                raise
            for trial, rows in zip(asked, results, strict=True):
                successes = _successes(rows)
                trial.set_user_attr("successes", sum(successes.values()))
                trial.set_user_attr("trials", len(successes))
                study.tell(trial, sum(successes.values()) / len(successes))
            done += len(asked)
            bar.update(len(asked))
    chosen = study.best_trial
    best = {
        "value": study.best_value,
        "params": study.best_params,
        "trials": len(study.trials),
        "method": method,
        "best_trial": chosen.number,
        "tuning": _rate(chosen.user_attrs.get("successes"), chosen.user_attrs.get("trials")),
    }
    if held_out:
        best["held_out"] = _held_out(study, base, spaces, method, protocol, held_out_seed)
    (out / "best.json").write_text(json.dumps(best, indent=2))
    study.trials_dataframe().to_csv(out / "study_trials.csv", index=False)
    return best


def _suggest(trial, spaces: list[SearchSpace]) -> dict:
    """The values the sampler draws for ``trial`` (an ``optuna.Trial``) from each space."""
    values = {}
    for space in spaces:
        if space.choices:
            values[space.name] = trial.suggest_categorical(space.name, list(space.choices))
        elif isinstance(space.low, int):
            values[space.name] = trial.suggest_int(space.name, space.low, space.high)
        else:
            values[space.name] = trial.suggest_float(space.name, space.low, space.high)
    return values


def _evaluate(configs: list[RunConfig], protocol: ProtocolConfig | None) -> list[list[dict]]:
    """Each config's rows. Run together, as a sweep's points are (one set of workers, one
    backend: on MJX one pool of worlds; each view drawn and analysed once for the configs that
    see their trials alike); on Ray one after another."""
    from eval.execution import dispatch

    if configs[0].ray:
        return [dispatch.run_trials(config, protocol)[0] for config in configs]
    return [point.ordered() for point in dispatch.run_points(configs, protocol)]


def _successes(rows: list[dict]) -> dict[int, bool]:
    """Each grasp trial's success (one method's rows), by trial number."""
    return {row["trial"]: row["outcome"] == "success" for row in rows}


def _rate(successes: int | None, trials: int | None) -> dict | None:
    """A success count as ``summary.json`` gives one (``rate_entry``); None for a study trial
    stored before counts were kept."""
    return None if successes is None or not trials else rate_entry(successes, trials)


def _held_out(
    study, base: RunConfig, spaces: list[SearchSpace], method: str, protocol, seed: int
) -> dict:
    """The best parameters and the run's own values on held-out trials (those of ``seed``),
    with McNemar's exact paired test; kept in the study, so a resumed study whose best and
    held-out seed have not changed does not run them again."""
    chosen = study.best_trial.number
    stored = study.user_attrs.get("held_out")
    if stored is not None and (stored["best_trial"], stored["seed"]) == (chosen, seed):
        return stored
    fresh = dataclasses.replace(base, methods=(method,), seed=seed)
    own = {space.name: getattr(base, space.name) for space in spaces}
    best, ours = _evaluate([dataclasses.replace(fresh, **study.best_params), fresh], protocol)
    best_won, ours_won = _successes(best), _successes(ours)
    paired = best_won.keys() & ours_won.keys()
    held = {
        "best_trial": chosen,
        "seed": fresh.seed,
        "best": rate_entry(sum(best_won.values()), len(best_won)),
        "own": {
            "params": json.loads(json.dumps(own)),
            **rate_entry(sum(ours_won.values()), len(ours_won)),
        },
        "mcnemar_p": mcnemar_p(
            sum(best_won[t] and not ours_won[t] for t in paired),
            sum(ours_won[t] and not best_won[t] for t in paired),
        ),
    }
    study.set_user_attr("held_out", held)
    return held
