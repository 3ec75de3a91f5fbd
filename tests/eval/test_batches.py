"""How a run's trials are grouped: the shards of host work (8 trials of one object, a small
remainder joined to the last), and the objects sharing a padded model structure under MuJoCo
Warp (the configured number; all in one with mesh slots; else 25 raised until a structure holds
4,096 trials, at most 250); counts worked by hand."""

from __future__ import annotations

import pytest

from eval.config import RunConfig
from eval.execution.batches import objects_per_structure, shards
from eval.trial.sampling import TrialSpec

BOTH = ("denoun", "suzuki")


@pytest.mark.parametrize(
    ("poses", "reps", "methods", "expected"),
    [
        (3, 334, BOTH, 25),  # 2,004 trials an object: 25 objects hold far more than 4,096
        (1, 10, BOTH, 205),  # 20 an object: 4,096 / 20 = 204.8, so 205 objects
        (1, 10, ("denoun",), 250),  # 10 an object would take 410: held at 250
        (1, 2, BOTH, 250),  # 4 an object: 1,024 objects, held at 250
        (2, 50, BOTH, 25),  # 200 an object: 21 objects would do, 25 at least
    ],
)
def test_structures_grow_to_hold_4096_trials_between_25_and_250_objects(
    poses, reps, methods, expected
):
    config = RunConfig(poses=poses, reps=reps, methods=methods)
    assert objects_per_structure(config) == expected


def test_a_configured_number_of_objects_per_structure_is_kept():
    config = RunConfig(poses=1, reps=2, methods=BOTH, mjx_objects_per_structure=7)
    assert objects_per_structure(config) == 7


@pytest.mark.parametrize(
    ("count", "sizes"),
    [(10, [10]), (11, [11]), (12, [8, 4]), (3, [3]), (16, [8, 8]), (19, [8, 11]), (0, [])],
)
def test_an_objects_trials_are_shards_of_8_a_remainder_under_4_joining_the_last(count, sizes):
    trials = [TrialSpec(i, "tube", 0, 0, i, (0.6, 0.0), 0.0, 1.0, 1.0, i) for i in range(count)]
    cut = shards(("tube", "gloves"), trials)
    assert [len(part) for _, part in cut] == sizes
    assert [t for _, part in cut for t in part] == trials  # in order, each once


@pytest.mark.parametrize(
    ("mesh_slots", "configured", "sizes"),
    [
        (True, None, (3,)),  # slots: every object in one structure, whatever the rule says
        (True, 2, (2, 1)),  # a configured number holds for slots too
        (False, None, (3,)),  # every hull: 25 at least, so the three share one
        (False, 1, (1, 1, 1)),
    ],
)
def test_a_backend_with_mesh_slots_pads_all_objects_into_one_structure(
    mesh_slots, configured, sizes
):
    from types import SimpleNamespace

    from eval.execution.batches import padded_scenes
    from mjcf import library

    names = ("tube", "gloves", "screwdriver")
    prepared = {name: SimpleNamespace(asset=library.resolve(name)) for name in names}
    backend = SimpleNamespace(pads_objects=True, mesh_slots=mesh_slots)
    config = RunConfig(objects=names, poses=1, reps=1, mjx_objects_per_structure=configured)
    padded = padded_scenes(prepared, config, backend)
    assert padded.sizes == sizes
    assert all(scene.mesh_slots == mesh_slots for scene in padded.scenes)
