"""Shared test fixtures: the real meshes in ../shared (skipped cleanly where absent)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
SHARED_OBJECTS = SHARED / "objects" / "pybullet"
KINECT_SCENE = SHARED / "clouds" / "milk_cartoon_all_small_clorox.pcd"


def shared_manifest() -> list[dict]:
    """Entries of ../shared/objects/pybullet/manifest.json, or [] where the folder is absent."""
    manifest = SHARED_OBJECTS / "manifest.json"
    if not manifest.is_file():
        return []
    return json.loads(manifest.read_text())["objects"]


@pytest.fixture
def shared_objects() -> Path:
    if not SHARED_OBJECTS.is_dir():
        pytest.skip("../shared/objects/pybullet is not beside this checkout")
    return SHARED_OBJECTS


@pytest.fixture
def kinect_scene() -> Path:
    """PCL's real Kinect table scene (organised, camera frame, DATA binary_compressed)."""
    if not KINECT_SCENE.is_file():
        pytest.skip("../shared/clouds is not beside this checkout")
    return KINECT_SCENE
