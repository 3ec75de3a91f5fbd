"""From planned trials to the backend's batches and back to rows: the shards the host work is
cut into, the batch of a group of trials (on a padded scene when the backend pads objects),
and the classification of each simulated trial from its checkpoint sensors."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
from tqdm import tqdm

from eval.backends import Backend, Batch, SharedModel, Stops, make_backend
from eval.config import (
    MOST_OBJECTS_PER_STRUCTURE,
    OBJECTS_PER_STRUCTURE,
    STRUCTURE_TRIALS,
    RunConfig,
)
from eval.execution.spawning import SHARD_TRIALS
from eval.timer import Timer
from eval.trial.objects import PreparedObject
from eval.trial.prepare import Pending
from eval.trial.protocol import CHECKPOINTS, ProtocolConfig
from eval.trial.sampling import TrialSpec
from eval.trial.verdict import SETTLING, HeldTest, classify, read_checkpoints
from mjcf import scene
from mjcf.padded import PaddedScenes, pad_in_groups


def shards(objects: tuple[str, ...], trials: list[TrialSpec]) -> list[tuple[str, list[TrialSpec]]]:
    """Each object's trials, in order, cut into shards of ``SHARD_TRIALS``, a remainder of fewer
    than half a shard joining the shard before it: each shard builds its object's scene and
    opens a camera on it again (a dataset's 10 trials an object were shards of 8 and 2)."""
    cut = []
    for name in objects:
        mine = [t for t in trials if t.object == name]
        starts = list(range(0, len(mine), SHARD_TRIALS))
        if len(starts) > 1 and len(mine) - starts[-1] < SHARD_TRIALS / 2:
            starts.pop()
        ends = [*starts[1:], len(mine)] if mine else []
        cut += [(name, mine[a:b]) for a, b in zip(starts, ends, strict=True)]
    return cut


def padded_scenes(
    prepared: dict[str, PreparedObject], config: RunConfig, backend: Backend
) -> PaddedScenes | None:
    """The objects padded to model structures for a backend that batches them together: all
    in one where the backend points hull geoms at each world's meshes (its step cost does not
    grow with the objects), else at most ``objects_per_structure(config)`` each; a number set
    in ``config`` holds for both."""
    if not backend.pads_objects:
        return None
    assets = [item.asset for item in prepared.values()]
    slots = backend.mesh_slots
    every = slots and config.mjx_objects_per_structure is None
    per_structure = len(assets) if every else objects_per_structure(config)
    return pad_in_groups(assets, per_structure, config.gripper, mesh_slots=slots)


def objects_per_structure(config: RunConfig) -> int:
    """``config.mjx_objects_per_structure``; if none, ``OBJECTS_PER_STRUCTURE``, raised to as
    many objects as hold ``STRUCTURE_TRIALS`` trials (each object's: its poses, repetitions
    and methods) but not past ``MOST_OBJECTS_PER_STRUCTURE``."""
    if config.mjx_objects_per_structure is not None:
        return config.mjx_objects_per_structure
    per_object = config.poses * config.reps * len(config.methods)
    holding = -(-STRUCTURE_TRIALS // per_object)
    return min(MOST_OBJECTS_PER_STRUCTURE, max(OBJECTS_PER_STRUCTURE, holding))


def trial_model(item: PreparedObject, trial: TrialSpec) -> mujoco.MjModel:
    """The model a trial simulates: its object's, with the trial's drawn mass, friction and
    contact softness."""
    model = item.built.model
    if (trial.mass_scale, trial.friction_scale, trial.softness_scale) == (1.0, 1.0, 1.0):
        return model
    model = copy.copy(model)  # this trial's object differs: its own model
    apply_draws(model, trial)
    return model


def apply_draws(model: mujoco.MjModel, trial: TrialSpec) -> None:
    """Gives ``model``'s object, in place, the trial's drawn mass, friction and softness."""
    body = model.body(scene.OBJECT).id
    model.body_mass[body] *= trial.mass_scale
    model.body_inertia[body] *= trial.mass_scale
    model.geom_friction[model.geom_bodyid == body, 0] *= trial.friction_scale
    model.geom_solref[model.geom_bodyid == body, 0] *= trial.softness_scale
    mujoco.mj_setConst(model, mujoco.MjData(model))  # derived quantities follow the new mass


@dataclass
class Simulation:
    """What simulating planned trials needs: the objects, the protocol, the backend (one for
    the run: MJX keeps its compilations; none while it is being made), the padded scenes if it
    pads objects, and the timer.
    """

    prepared: dict[str, PreparedObject]
    protocol: ProtocolConfig
    backend: Backend | None
    padded: PaddedScenes | None
    timer: Timer

    @classmethod
    def for_run(
        cls,
        prepared: dict[str, PreparedObject],
        config: RunConfig,
        protocol: ProtocolConfig,
        timer: Timer,
        backend: Backend | None = None,
    ) -> Simulation:
        """The simulation of a run: its backend (default: the configured one) and, where the
        backend pads objects, the padded scenes of ``prepared``."""
        backend = backend or make_backend(config)
        return cls(prepared, protocol, backend, padded_scenes(prepared, config, backend), timer)

    def structure(self, name: str) -> int | str:
        """The batch a trial of object ``name`` joins: its padded structure's number, or (not
        padded) the object."""
        return name if self.padded is None else self.padded.index(name)

    def run(self, pending: list[Pending], bar: tqdm | None = None) -> list[dict]:
        """The rows of ``pending``: a batch per padded structure, else per object."""
        groups: dict[int | str, list[Pending]] = {}
        for p in pending:
            groups.setdefault(self.structure(p.trial.object), []).append(p)
        rows = []
        for group in groups.values():
            with self.timer.stage("physics"):
                traces = self.backend.run(self.batch(group))
            rows += self.record(group, traces, bar)
        return rows

    def batch(self, group: list[Pending]) -> Batch:
        """The backend's batch of ``group``'s trials (on their padded scene if there is one:
        they share it)."""
        models = [trial_model(self.prepared[p.trial.object], p.trial) for p in group]
        built = self.prepared[group[0].trial.object].built  # its sensors are every trial's
        return Batch(
            models=models,
            initial_states=np.array([p.state for p in group]),
            controls=[p.controls for p in group],
            checkpoints=np.array([p.checkpoints for p in group]),
            shared=self._shared(group, models) if self.padded else None,
            stops=Stops(SETTLING, HeldTest.of(built.model, built.cell.table_top, self.protocol)),
        )

    def record(self, group: list[Pending], traces: np.ndarray, bar: tqdm | None = None) -> list:
        """The rows of ``group``'s simulated trials, classified from their checkpoint sensors."""
        rows = []
        for p, trace in zip(group, traces, strict=True):
            built = self.prepared[p.trial.object].built
            points = read_checkpoints(built.model, built.gripper.touch_sensors, trace)
            outcome = classify(points, built.cell.table_top, self.protocol)
            moved = points[CHECKPOINTS.index("moved")]
            rows.append({**p.row, "outcome": outcome, "object_z_moved": float(moved.object_pos[2])})
            if bar is not None:
                bar.update()
        return rows

    def _shared(self, group: list[Pending], models: list[mujoco.MjModel]) -> SharedModel:
        """The padded model and each trial's values (computed once per distinct model)."""
        assert self.padded is not None
        padded = self.padded.of(group[0].trial.object)
        values: dict[int, dict] = {}
        for p, model in zip(group, models, strict=True):
            if id(model) not in values:
                values[id(model)] = padded.values(p.trial.object, model)
        return SharedModel(padded.model, [values[id(model)] for model in models])
