"""Steps/s and GPU memory of MuJoCo Warp against the number of objects padded into one model
structure (``mjcf.padded``), for ``--sizes`` (default 5, 25, 100, 250, 1000), on one GPU, in
each ``--layouts`` (default both): ``every`` (the body carries every object's hulls) and
``slots`` (as many hull geoms as one object has, pointed at each world's meshes).

The objects are synthetic so that the GPU host needs neither CoACD nor a dataset: object k is a
cluster of 1 to 8 boxes (the hull counts CoACD gives real objects here: 2 to 8), 4 to 12 cm
across. Every world holds one of the objects (spread evenly over the worlds) dropped from 2 cm
onto the table beside the arm at home, the gripper open: contacts with the table, every other
object's hulls absent. Reports the steps/s of ``--steps`` steps (after one block of warm-up),
the GPU memory in use, and each size's rate against the smallest size's; and, as a check that
the padded objects stay absent, the highest any object ends above the table.

    python scripts/bench_padded.py --worlds 8192 --steps 1024
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco
import numpy as np
import trimesh


def synthetic_object(k: int, rng: np.random.Generator):
    """Object k: 1-8 boxes overlapping about a centre, with the mass properties of their union."""
    from mjcf.objects import ObjectAsset

    boxes = []
    for _ in range(1 + k % 8):
        extents = rng.uniform(0.02, 0.06, size=3)
        box = trimesh.creation.box(extents)
        box.apply_translation(rng.uniform(-0.02, 0.02, size=3))
        boxes.append(box)
    union = trimesh.util.concatenate(boxes).convex_hull
    union.apply_translation(-union.center_mass)
    hulls = tuple(np.asarray(b.vertices) - union.center_mass for b in boxes)
    # Mass and friction of a plausible small object: the benchmark times steps and judges no
    # grasp, so no result depends on them.
    return ObjectAsset(
        name=f"synthetic_{k:03d}",
        vertices=np.asarray(union.vertices),
        faces=np.asarray(union.faces, dtype=np.int32),
        hulls=hulls,
        mass=0.15,
        inertia=np.asarray(union.moment_inertia) * 0.15 / union.volume,
        friction=0.6,
        source="synthetic",
    )


def batch_of(assets: list, own: list, worlds: int, steps: int, mesh_slots: bool):
    """A padded batch: world w drops object w % len(assets) (its scene ``own[w]``) onto the
    table."""
    from eval.backends import Batch, SharedModel, initial_state
    from mjcf import scene
    from mjcf.padded import pad_scenes

    padded = pad_scenes(assets, mesh_slots=mesh_slots)
    states, values, controls = [], [], []
    for built, asset in zip(own, assets, strict=True):
        data = built.home_data()
        qpos = data.joint(scene.OBJECT_JOINT).qpos
        qpos[:3] = [*built.cell.table_centre, built.cell.table_top + 0.02 + asset.extents.max()]
        mujoco.mj_forward(built.model, data)
        states.append(initial_state(built.model, data))
        values.append(padded.values(asset.name, built.model))
        controls.append(np.tile(data.ctrl, (steps, 1)))
    rows = np.arange(worlds) % len(assets)
    batch = Batch(
        models=[own[r].model for r in rows],
        initial_states=np.array([states[r] for r in rows]),
        controls=[controls[r] for r in rows],
        checkpoints=np.full((worlds, 1), steps - 1),
        shared=SharedModel(padded.model, [values[r] for r in rows]),
    )
    return padded, batch, own[0]


def measure(assets: list, own: list, worlds: int, steps: int, contacts: int, layout: str) -> dict:
    """Steps/s of one chunk of ``worlds`` worlds after a block of warm-up, GPU memory, and
    the highest object above the table at the end."""
    import warp as wp

    from eval.backends import mjx_device
    from eval.backends.mjx_device import constraint_rows, warp_model
    from eval.backends.warp_native import NativeWarp

    block = mjx_device.BLOCK_STEPS
    padded, batch, one = batch_of(assets, own, worlds, steps + block, layout == "slots")
    model = warp_model(padded.model)
    device = "cuda:0" if wp.is_cuda_available() else "cpu"
    built_at = time.perf_counter()
    run = NativeWarp(model, batch, device).start(
        np.arange(worlds), steps + block, contacts, constraint_rows(model, contacts)
    )
    run.advance()  # the first block: graph capture, kernels loaded
    wp.synchronize_device(device)
    started = time.perf_counter()
    while run.advance():
        pass
    sensors, overflow = run.result()
    seconds = time.perf_counter() - started
    adr = one.model.sensor("object_pos").adr[0] + 2
    used = wp.get_mempool_used_mem_current(device) if device != "cpu" else 0
    return {
        "layout": layout,
        "objects": len(assets),
        "hull_geoms": int(sum(len(a.hulls) for a in assets)),
        "ngeom": int(padded.model.ngeom),
        "worlds": worlds,
        "steps_per_s": round(worlds * steps / seconds),
        "setup_s": round(started - built_at, 2),
        "gpu_mem_mb": round(used / 2**20),
        "highest_object_m": round(float(np.nanmax(sensors[:, 0, adr])) - one.cell.table_top, 4),
        "overflowed_worlds": int((overflow & mjx_device.CAPACITY_OVERFLOW != 0).sum()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="5,25,100,250,1000", help="objects per padded structure")
    parser.add_argument("--layouts", default="every,slots", help="every, slots or both")
    parser.add_argument("--worlds", type=int, default=8192)
    parser.add_argument("--steps", type=int, default=1024, help="steps timed, after warm-up")
    parser.add_argument("--contacts", type=int, default=64, help="contact buffer per world")
    args = parser.parse_args()
    import warp as wp

    from mjcf import scene

    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    sizes = [int(s) for s in args.sizes.split(",")]
    rng = np.random.default_rng(0)
    assets = [synthetic_object(k, rng) for k in range(max(sizes))]
    own = [scene.build_scene(a) for a in assets]
    results = []
    for layout in args.layouts.split(","):
        mine = [
            measure(assets[:n], own[:n], args.worlds, args.steps, args.contacts, layout)
            for n in sizes
        ]
        for entry in mine:
            entry["rate_vs_smallest"] = round(entry["steps_per_s"] / mine[0]["steps_per_s"], 3)
        results += mine
    device = wp.get_device("cuda:0" if wp.is_cuda_available() else "cpu")
    print(json.dumps({"device": device.name, "sizes": results}, indent=1))


if __name__ == "__main__":
    main()
