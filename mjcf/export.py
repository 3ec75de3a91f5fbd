"""MJCF out: an object on its own, or a trial's whole cell, as XML that plain MuJoCo loads.

Everything is in the one file: the convex parts and the visual surface as inline mesh
vertices (``<mesh vertex=...>``), the mass and full inertia, each part's friction, priority and
contact dimension, as the runs use them. ``mujoco.MjModel.from_xml_path`` loads it, and the
object's ``<body>`` can be copied into another project's model. Numbers are as MuJoCo's XML
writer prints them: 6 significant digits.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from mjcf.objects import ObjectAsset
from mjcf.scene import add_object, build_spec


def _file_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(name).stem if "/" in name else name)


def object_spec(asset: ObjectAsset) -> mujoco.MjSpec:
    """A model holding only ``asset``'s body (free joint, parts, inertia), at the origin."""
    spec = mujoco.MjSpec()
    spec.modelname = f"graspeval_object_{_file_name(asset.name)}"
    spec.compiler.degree = False
    add_object(spec, (asset,), (0.0, 0.0, 0.0))
    return spec


def export_object(asset: ObjectAsset, folder: Path, name: str | None = None) -> Path:
    """Writes ``asset`` as ``folder/NAME.xml`` (``name``, else the object's); returns the path."""
    spec = object_spec(asset)
    spec.compile()
    path = folder / f"{_file_name(name or asset.name)}.xml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(spec.to_xml())
    return path


def export_cell(
    asset: ObjectAsset,
    gripper: str,
    state: np.ndarray,
    controls: np.ndarray,
    path: Path,
    change: Callable[[mujoco.MjModel], None] | None = None,
) -> Path:
    """Writes the cell of a trial (arm, gripper, camera, table, ``asset``) with its initial
    ``state`` (``mjSTATE_FULLPHYSICS``) as the keyframe ``initial``, its first control in it;
    ``change`` alters the compiled model's values first (a trial's drawn mass or friction),
    and the XML holds them."""
    spec, _ = build_spec(asset, gripper)
    model = spec.compile()
    if change is not None:
        change(model)
        spec.copy_back(model)
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    spec.add_key(
        name="initial", time=float(data.time), qpos=data.qpos.tolist(), qvel=data.qvel.tolist(),
        act=data.act.tolist(), ctrl=controls[0].tolist(),
    )  # fmt: skip
    spec.compile()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(spec.to_xml())
    return path
