"""Padding several objects to one model structure: each object's values reproduce its own scene."""

from __future__ import annotations

import numpy as np
import pytest

from mjcf import library, scene
from mjcf.padded import MASS_FIELDS, PaddingError, pad_in_groups, pad_scenes


@pytest.fixture(scope="module")
def objects():
    assets = [library.resolve(name) for name in ("tube", "gloves", "screwdriver")]
    return assets, {a.name: scene.build_scene(a).model for a in assets}, pad_scenes(assets)


def test_the_padded_body_carries_every_objects_hulls(objects):
    assets, own, padded = objects
    assert padded.hulls == tuple(len(a.hulls) for a in assets)
    geoms = np.concatenate([padded.hull_geoms(a.name) for a in assets])
    assert len(set(geoms)) == sum(padded.hulls)
    # everything but the object is the same scene: robot, cell, sensors, actuators
    tube = own["tube"]
    for size in ("nbody", "njnt", "nv", "nu", "nsensordata", "nsite"):
        assert getattr(padded.model, size) == getattr(tube, size)
    assert padded.model.ngeom == tube.ngeom - len(assets[0].hulls) + sum(padded.hulls)
    # a general (non-diagonal) placeholder inertia: any object's inertia fits its structure
    assert padded.model.body_simple[-1] == 0


def test_an_objects_values_are_its_own_mass_properties_and_only_its_hulls(objects):
    assets, own, padded = objects
    for asset in assets:
        values = padded.values(asset.name, own[asset.name])
        for field in MASS_FIELDS:
            np.testing.assert_array_equal(values[field], getattr(own[asset.name], field))
        mine = padded.hull_geoms(asset.name)
        present = set(np.flatnonzero(~np.isnan(values["geom_rbound"])))
        hulls = set(np.flatnonzero(padded.model.geom_bodyid == padded.model.nbody - 1))
        hulls -= {padded.model.geom("object_visual").id}
        assert present & hulls == set(mine)  # the other objects' hulls are absent
        theirs = [own[asset.name].geom(f"object_hull_{i}").id for i in range(len(mine))]
        np.testing.assert_allclose(values["geom_rbound"][mine], own[asset.name].geom_rbound[theirs])
        np.testing.assert_array_equal(
            values["geom_solref"][mine], own[asset.name].geom_solref[theirs]
        )
        # the hull geoms compile to the same frames in either scene
        np.testing.assert_allclose(padded.model.geom_pos[mine], own[asset.name].geom_pos[theirs])


def test_a_model_of_another_object_is_refused(objects):
    _, own, padded = objects
    with pytest.raises(PaddingError, match="not one of the padded objects"):
        padded.values("duct_tape", own["tube"])
    with pytest.raises(PaddingError, match="hulls differ"):
        padded.values("gloves", own["tube"])
    with pytest.raises(PaddingError, match="fewer hulls"):
        padded.values("tube", own["gloves"])  # 2 hulls where the tube was padded with 8


def test_objects_padded_in_groups_fill_as_few_structures_of_near_equal_size(objects):
    assets, own, _ = objects
    five = [*assets, *assets[:2]]  # names repeat: each structure holds its own group
    sizes = [len(p.names) for p in pad_in_groups(five, 2).scenes]
    assert sizes == [2, 1, 2]  # 3 structures of at most 2, not 2 + 2 + 1
    groups = pad_in_groups(assets, 2)
    assert [p.names for p in groups.scenes] == [("tube", "gloves"), ("screwdriver",)]
    assert groups.index("tube") == groups.index("gloves") == 0
    assert groups.sizes == (2, 1)
    values = groups.of("screwdriver").values("screwdriver", own["screwdriver"])
    np.testing.assert_array_equal(values["body_mass"], own["screwdriver"].body_mass)
    assert [p.names for p in pad_in_groups(assets, 3).scenes] == [("tube", "gloves", "screwdriver")]
    with pytest.raises(PaddingError, match="not one of the padded objects"):
        groups.index("duct_tape")


def test_mesh_slots_point_one_objects_worth_of_hull_geoms_at_each_objects_meshes(objects):
    assets, own, _ = objects
    padded = pad_scenes(assets, mesh_slots=True)
    tube = own["tube"]  # the most hulls (8): the slot structure is the tube's own scene's shape
    assert padded.model.ngeom == tube.ngeom and padded.model.nmesh == tube.nmesh + 2 + 3
    for asset in assets:
        model = own[asset.name]
        values = padded.values(asset.name, model)
        slots = padded.hull_geoms(asset.name)
        np.testing.assert_array_equal(slots, np.arange(len(asset.hulls)) + slots[0])
        theirs = [model.geom(f"object_hull_{i}").id for i in range(len(asset.hulls))]
        for slot, geom in zip(slots, theirs, strict=True):
            mesh, own_mesh = values["geom_dataid"][slot], model.geom_dataid[geom]
            first, n = padded.model.mesh_vertadr[mesh], padded.model.mesh_vertnum[mesh]
            own_first = model.mesh_vertadr[own_mesh]
            assert n == model.mesh_vertnum[own_mesh]
            np.testing.assert_array_equal(
                padded.model.mesh_vert[first : first + n],
                model.mesh_vert[own_first : own_first + n],
            )
        for field in ("geom_pos", "geom_quat", "geom_size", "geom_aabb", "geom_rbound"):
            np.testing.assert_array_equal(values[field][slots], getattr(model, field)[theirs])
        unused = np.arange(slots[0] + len(asset.hulls), slots[0] + 8)
        assert np.isnan(values["geom_rbound"][unused]).all()  # absent from the broadphase
