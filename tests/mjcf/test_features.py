"""Shape features against solids whose extents and volumes are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from mjcf.features import narrowest_width, object_features
from mjcf.objects import ObjectAsset


def _asset(mesh: trimesh.Trimesh, hulls: int = 1) -> ObjectAsset:
    return ObjectAsset(
        name="shape", vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces),
        hulls=tuple(np.zeros((4, 3)) for _ in range(hulls)), mass=0.3, inertia=np.eye(3) * 1e-4,
        friction=0.5, source="test",
    )  # fmt: skip


def test_a_turned_box_has_its_extents_ratios_and_is_convex():
    box = trimesh.creation.box([0.3, 0.1, 0.05])
    box.apply_transform(trimesh.transformations.rotation_matrix(0.7, [1, 2, 3]))  # any placement
    features = object_features(_asset(box, hulls=2))
    assert features["size"] == pytest.approx(0.3)
    assert features["elongation"] == pytest.approx(1 - 0.1 / 0.3)
    assert features["flatness"] == pytest.approx(1 - 0.05 / 0.1)
    assert features["convexity"] == pytest.approx(1.0)
    assert (features["hulls"], features["mass"]) == (2, 0.3)


def test_a_hollow_tube_is_as_convex_as_its_wall_is_thick():
    tube = trimesh.creation.annulus(r_min=0.02, r_max=0.025, height=0.2, sections=256)
    features = object_features(_asset(tube))
    assert features["convexity"] == pytest.approx(1 - (0.02 / 0.025) ** 2, rel=1e-3)
    assert features["elongation"] == pytest.approx(1 - 0.05 / 0.2, abs=1e-3)


def test_an_open_surface_has_no_convexity():
    sheet = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], [[0, 1, 2]], process=False)
    assert object_features(_asset(sheet))["convexity"] is None


def test_the_narrowest_width_of_a_turned_box_is_its_shortest_side():
    box = trimesh.creation.box([0.3, 0.2, 0.16])
    box.apply_transform(trimesh.transformations.euler_matrix(0.4, 0.9, -0.3))
    assert narrowest_width(np.asarray(box.vertices)) == pytest.approx(0.16, rel=1e-9)


def test_a_tetrahedron_is_narrowest_between_two_edges_not_over_a_facet():
    # Regular, edge 2 sqrt(2): 2 between opposite edges, 4 / sqrt(3) from a facet to its apex.
    tetrahedron = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    assert narrowest_width(tetrahedron) == pytest.approx(2.0, rel=1e-9)
    assert narrowest_width(tetrahedron, fits=3.0) == pytest.approx(4 / np.sqrt(3), rel=1e-9)
    assert narrowest_width(tetrahedron, fits=1.0) == pytest.approx(2.0, rel=1e-9)
