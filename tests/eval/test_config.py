"""A run's fields as a Python caller gives them: normalised to their types, or refused by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import eval
from eval.config import RunConfig
from eval.errors import RunConfigError


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"poses": "2"}, "poses must be an integer; got '2'"),
        ({"poses": True}, "poses must be an integer; got True"),
        ({"h": None}, "h must be a number; got None"),
        ({"h": float("nan")}, "h must be a finite number; got nan"),
        ({"crop_x_min": "0.1"}, "crop_x_min must be a number; got '0.1'"),
        ({"camera_jitter": 1.0}, "camera_jitter must be a tuple or list; got 1.0"),
        (
            {"camera_jitter": (1.0, 2.0, 3.0)},
            "camera_jitter needs 2 values; got 3 in (1.0, 2.0, 3.0)",
        ),
        ({"noise": "kinect"}, "noise must be one of kinect_v2, simple, none; got 'kinect'"),
        ({"centroid_correction": 1}, "centroid_correction must be true or false; got 1"),
        ({"objects": ("tube", 3)}, "objects must be a string; got 3"),
    ],
)
def test_a_value_of_another_type_is_refused_naming_the_field(fields, message):
    with pytest.raises(RunConfigError) as error:
        RunConfig(**{"objects": ("tube",), **fields})
    assert str(error.value) == message


def test_values_a_python_caller_writes_are_held_as_the_fields_types():
    config = RunConfig(
        objects=[Path("tube")],
        poses=np.int64(2),
        h=1,
        camera_jitter=[1, 2],
        mass=None,
        out=Path("/tmp/somewhere"),
    )
    assert config.objects == ("tube",) and config.out == "/tmp/somewhere"
    assert type(config.poses) is int and config.poses == 2
    assert type(config.h) is float and config.h == 1.0
    assert config.camera_jitter == (1.0, 2.0) and type(config.camera_jitter[0]) is float
    assert config.identity() == RunConfig(objects=("tube",), poses=2, h=1.0,
                                          camera_jitter=(1.0, 2.0)).identity()  # fmt: skip


def test_evaluate_refuses_a_mistyped_field_before_any_work(tmp_path):
    with pytest.raises(RunConfigError, match=r"reps must be an integer; got 2\.5"):
        eval.evaluate(objects="tube", reps=2.5, out=str(tmp_path / "never"))
    assert not (tmp_path / "never").exists()
