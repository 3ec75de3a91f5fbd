"""Objects from meshes: caps on hulls, mass, cache, resting poses, and refusals of bad meshes."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from mjcf import decompose as decomposition
from mjcf import library, objects, poses, scene
from mjcf.decompose import DecompositionParams
from tests.conftest import shared_manifest

CAPS = DecompositionParams()


def _check_caps(asset: objects.ObjectAsset) -> None:
    assert 1 <= len(asset.hulls) <= CAPS.max_hulls
    assert all(4 <= len(h) <= CAPS.max_hull_vertices for h in asset.hulls)


def _rests(asset: objects.ObjectAsset, count: int = 3) -> None:
    """From each top resting pose: settles within 1 s without toppling over (a curved bottom
    may roll a little), then stays put; no penetration."""
    built = scene.build_scene(asset)
    model = built.model
    for pose in poses.stable_poses(asset, count):
        data = built.home_data()
        built.place_object(data, pose, (0.55, 0.05), 0.7)
        start = data.joint(scene.OBJECT_JOINT).qpos.copy()
        for _ in range(500):
            mujoco.mj_step(model, data)
        settled = data.joint(scene.OBJECT_JOINT).qpos.copy()
        for _ in range(500):
            mujoco.mj_step(model, data)
        end = data.joint(scene.OBJECT_JOINT).qpos
        turned = np.degrees(2 * np.arccos(min(1.0, abs(start[3:] @ settled[3:]))))
        assert turned < 30.0, f"{asset.name} pose {pose.index} toppled ({turned:.1f} deg)"
        assert np.linalg.norm(end[:3] - settled[:3]) < 1e-3, f"{asset.name} drifts"
        velocity = data.joint(scene.OBJECT_JOINT).qvel
        assert np.linalg.norm(velocity[:3]) < 5e-3 and np.linalg.norm(velocity[3:]) < 0.1
        depth = min((c.dist for c in data.contact[: data.ncon]), default=0.0)
        assert depth > -1e-3, f"{asset.name} pose {pose.index} sinks {depth * 1000:.1f} mm"


@pytest.mark.parametrize("name", sorted(library.BUILTINS))
def test_builtins_build_within_caps_with_their_masses_and_rest(name):
    asset = library.resolve(name)
    _check_caps(asset)
    assert asset.mass == library.BUILTINS[name].mass
    built = scene.build_scene(asset)
    assert built.model.body(scene.OBJECT).mass[0] == pytest.approx(asset.mass, rel=1e-6)
    _rests(asset)


def test_builtin_sizes_are_the_documented_ones():
    extents = {name: np.sort(library.resolve(name).extents) for name in library.BUILTINS}
    np.testing.assert_allclose(extents["tube"], [0.05, 0.05, 0.20], atol=1e-3)
    np.testing.assert_allclose(extents["duct_tape"], [0.05, 0.10, 0.10], atol=1e-3)
    np.testing.assert_allclose(extents["gloves"], [0.03, 0.12, 0.25], atol=1e-3)
    assert extents["screwdriver"][2] == pytest.approx(0.199, abs=2e-3)


MANIFEST = shared_manifest()


@pytest.mark.parametrize("entry", MANIFEST, ids=[e["name"] for e in MANIFEST])
def test_every_shared_mesh_builds_within_caps_and_rests(shared_objects, entry):
    asset = objects.build_object(
        objects.load_mesh(shared_objects / entry["file"], tuple(entry["scale"])),
        entry["name"],
        entry["file"],
        mass=entry["mass_kg"],
    )
    _check_caps(asset)
    np.testing.assert_allclose(np.sort(asset.extents), np.sort(entry["extents_m"]), atol=2e-3)
    _rests(asset, count=2)


def test_box_rests_on_each_face_with_the_largest_face_most_likely():
    box = objects.prepare_mesh(trimesh.creation.box([0.08, 0.06, 0.04]), "box")
    asset = objects.build_object(box, "box", "test", mass=0.2)
    found = poses.stable_poses(asset)
    assert [round(p.height, 4) for p in found] == [0.02, 0.03, 0.04]
    assert found[0].probability > found[1].probability > found[2].probability
    assert sum(p.probability for p in found) == pytest.approx(1.0, abs=1e-6)


def test_tube_lies_or_stands():
    found = poses.stable_poses(library.resolve("tube"))
    assert [round(p.height, 3) for p in found] == [0.025, 0.1]  # radius, half length


@pytest.fixture
def nothing_shipped(tmp_path, monkeypatch):
    """An empty cache and no shipped decompositions: every object goes through CoACD."""
    monkeypatch.setenv("GRASPEVAL_CACHE", str(tmp_path))
    monkeypatch.setattr(decomposition, "SHIPPED", tmp_path / "shipped")


def test_second_build_comes_from_the_cache(nothing_shipped):
    first = library.resolve("duct_tape")
    second = library.resolve("duct_tape")
    assert not first.cached and second.cached
    for a, b in zip(first.hulls, second.hulls, strict=True):
        np.testing.assert_array_equal(a, b)
    other = library.resolve("duct_tape", params=DecompositionParams(max_hulls=3))
    assert not other.cached and len(other.hulls) <= 3


def test_a_decomposition_past_its_timeout_leaves_the_object_out(tmp_path, nothing_shipped):
    hasty = DecompositionParams(timeout=0.05)  # CoACD takes seconds on this roll
    with pytest.raises(objects.ObjectError, match=r"CoACD took more than 0.05 s"):
        library.resolve("duct_tape", params=hasty)
    assert not list(tmp_path.rglob("*.npz"))  # nothing half-made is cached
    patient = library.resolve("duct_tape", params=DecompositionParams(timeout=300))
    assert library.resolve("duct_tape", params=hasty).cached  # the timeout is not in the key
    assert len(patient.hulls) >= 1


def test_the_builtins_decompositions_ship_and_no_other_object_is_taken_for_one(
    tmp_path, monkeypatch
):
    # A fresh machine: an empty cache, and CoACD refusing to run. Each built-in's parts come
    # from its shipped file (a missing one: run scripts/ship_hulls.py); the tube scaled is
    # another mesh, so it is decomposed, not handed a built-in's parts.
    monkeypatch.setenv("GRASPEVAL_CACHE", str(tmp_path))
    calls = []

    def refused(*args):
        calls.append(args)
        raise objects.ObjectError("CoACD refused by the test")

    monkeypatch.setattr(decomposition, "_coacd_with_timeout", refused)
    for name in library.BUILTINS:
        asset = library.resolve(name)
        assert asset.cached, f"{name}: no shipped decomposition (scripts/ship_hulls.py)"
        assert 1 <= len(asset.hulls) <= DecompositionParams().max_hulls
        assert all(4 <= len(h) <= DecompositionParams().max_hull_vertices for h in asset.hulls)
        # The parts are this object's: together they span its box, each side within a tenth of
        # its extent (CoACD's parts stand out of the screwdriver's by 7 %; the built-ins differ
        # in size by far more).
        parts, extent = np.vstack(asset.hulls), np.ptp(asset.vertices, axis=0)
        assert np.all(np.abs(parts.min(axis=0) - asset.vertices.min(axis=0)) <= 0.1 * extent)
        assert np.all(np.abs(parts.max(axis=0) - asset.vertices.max(axis=0)) <= 0.1 * extent)
    assert not calls and not list(tmp_path.rglob("*.npz"))  # nothing decomposed or written
    with pytest.raises(objects.ObjectError, match="refused by the test"):
        library.resolve("tube", scale=1.1)
    assert len(calls) == 1


def test_resting_poses_come_back_from_the_cache_unchanged(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPEVAL_CACHE", str(tmp_path))
    box = objects.prepare_mesh(trimesh.creation.box([0.08, 0.06, 0.04]), "box")
    asset = objects.build_object(box, "box", "test", mass=0.2)
    computed = poses.stable_poses(asset)
    assert len(list((tmp_path / "poses").glob("*.npz"))) == 1
    again, first_two = poses.stable_poses(asset), poses.stable_poses(asset, 2)
    assert [p.index for p in first_two] == [0, 1]
    for a, b in zip(computed, again, strict=True):
        np.testing.assert_array_equal(a.rotation, b.rotation)
        assert (a.height, a.probability) == (b.height, b.probability)
    for a, b in zip(computed, first_two, strict=False):
        np.testing.assert_array_equal(a.rotation, b.rotation)


def test_mass_from_density_when_not_given(tmp_path):
    path = tmp_path / "cube.stl"
    trimesh.creation.box([0.05, 0.05, 0.05]).export(path)
    asset = library.resolve(str(path))
    assert asset.mass == pytest.approx(500.0 * 0.05**3, rel=1e-6)


def test_urdf_object_reads_scale_and_mass(shared_objects, tmp_path):
    entry = next(e for e in MANIFEST if e["name"] == "random_000")
    urdf = tmp_path / "thing.urdf"
    scale = " ".join(map(str, entry["scale"]))
    urdf.write_text(
        f'<robot name="thing"><link name="base"><inertial><mass value="0.37"/></inertial>'
        f'<visual><geometry><mesh filename="{shared_objects / entry["file"]}" scale="{scale}"/>'
        "</geometry></visual></link></robot>"
    )
    asset = library.resolve(str(urdf))
    assert asset.mass == pytest.approx(0.37)
    np.testing.assert_allclose(np.sort(asset.extents), np.sort(entry["extents_m"]), atol=2e-3)


def _urdf(path, filename: str, mesh: str = "", inertial: str = '<mass value="0.2"/>') -> str:
    path.write_text(
        f'<robot name="r"><link name="l"><inertial>{inertial}</inertial><visual><geometry>'
        f'<mesh filename="{filename}" {mesh}/></geometry></visual></link></robot>'
    )
    return str(path)


def test_a_urdf_finds_its_mesh_through_package_and_file_urls(tmp_path):
    # a ROS package's layout: the URDF in urdf/, the mesh in meshes/, named from the package root
    (tmp_path / "my_pkg" / "urdf").mkdir(parents=True)
    (tmp_path / "my_pkg" / "meshes").mkdir()
    trimesh.creation.box([0.05, 0.04, 0.03]).export(tmp_path / "my_pkg" / "meshes" / "box.obj")
    urdf = tmp_path / "my_pkg" / "urdf" / "thing.urdf"
    asset = library.resolve(_urdf(urdf, "package://my_pkg/meshes/box.obj"))
    assert asset.mass == pytest.approx(0.2)
    assert sorted(asset.extents) == pytest.approx([0.03, 0.04, 0.05])
    absolute = f"file://{tmp_path / 'my_pkg' / 'meshes' / 'box.obj'}"
    assert library.resolve(_urdf(tmp_path / "url.urdf", absolute)).mass == pytest.approx(0.2)
    with pytest.raises(objects.ObjectError, match=r"no mesh file package://other/box.obj \(look"):
        library.resolve(_urdf(tmp_path / "other.urdf", "package://other/box.obj"))
    # mass 0, pybullet's static body: the mass a mesh gets, volume x 500 kg/m^3
    static = library.resolve(_urdf(urdf, "../meshes/box.obj", inertial='<mass value="0"/>'))
    assert static.mass == pytest.approx(500 * 0.05 * 0.04 * 0.03)


@pytest.mark.parametrize(
    ("mesh", "inertial", "message"),
    [
        ('scale="1 1"', "", r"mesh scale must be 3 positive numbers, got '1 1'"),
        ('scale="a b c"', "", r"mesh scale must be 3 positive numbers, got 'a b c'"),
        ('scale="0 1 1"', "", r"mesh scale must be 3 positive numbers, got '0 1 1'"),
        ("", "<mass/>", r"inertial mass must be a positive number or 0, got ''"),
        ("", '<mass value="-1"/>', r"inertial mass must be a positive number or 0, got '-1'"),
        ("", '<mass value="heavy"/>', r"inertial mass must be a positive number or 0, got 'hea"),
    ],
)
def test_bad_urdf_values_are_refused_by_name(tmp_path, mesh, inertial, message):
    trimesh.creation.box([0.05, 0.04, 0.03]).export(tmp_path / "box.obj")
    with pytest.raises(objects.ObjectError, match=message):
        library.resolve(_urdf(tmp_path / "bad.urdf", "box.obj", mesh, inertial))


@pytest.mark.parametrize(
    ("content", "suffix", "message"),
    [
        (None, ".obj", "no such mesh file"),
        ("this is not a mesh", ".stl", "cannot read|no triangles"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", ".obj", "degenerate"),
        ("v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n", ".obj", "no triangles|degenerate"),
        ("", ".xyz", "unsupported mesh format"),
    ],
)
def test_bad_meshes_are_refused(tmp_path, content, suffix, message):
    path = tmp_path / f"bad{suffix}"
    if content is not None:
        path.write_text(content)
    with pytest.raises(objects.ObjectError, match=message):
        objects.load_mesh(path)


def test_a_sheet_or_a_needle_is_refused_as_thin_naming_its_extents(tmp_path):
    sheet = trimesh.creation.box([0.1, 0.08, 1e-6])
    needle = trimesh.creation.box([0.05, 0.04, 0.03])
    needle.vertices[needle.vertices[:, 2] > 0, 2] = 1e4  # a corrupt file's stray coordinate
    for mesh, extents in ((sheet, "0.1, 0.08, 1e-06"), (needle, "0.05, 0.04, 1e+04")):
        with pytest.raises(objects.ObjectError) as error:
            objects.prepare_mesh(mesh, "thin")
        assert str(error.value) == (
            f"thin: degenerate mesh, thinner than 1e-4 of its length along one axis "
            f"(extents {extents} m)"
        )


def test_mesh_in_millimetres_is_refused_with_a_hint(tmp_path):
    path = tmp_path / "mm.stl"
    trimesh.creation.box([50.0, 50.0, 50.0]).export(path)
    with pytest.raises(objects.ObjectError, match="--scale"):
        library.resolve(str(path))
    assert library.resolve(str(path), scale=0.001).extents == pytest.approx([0.05] * 3)


def test_unknown_names_are_refused():
    with pytest.raises(objects.ObjectError, match="unknown object"):
        library.resolve("teapot")
    with pytest.raises(objects.ObjectError, match="unknown gripper"):
        scene.build_scene(library.resolve("tube"), "hook")


@pytest.mark.parametrize(
    ("typed", "meant"),
    [("tub", "tube"), ("duct-tape", "duct_tape"), ("random_16", "random_016"), ("teapot", None)],
)
def test_a_mistyped_name_is_told_the_name_it_most_likely_meant(typed, meant):
    with pytest.raises(objects.ObjectError) as error:
        library.check_name(typed)
    hint = f"unknown object {typed!r} (did you mean {meant!r}?)"
    assert (hint in str(error.value)) if meant else "did you mean" not in str(error.value)


def test_resting_kinds_of_the_builtins_follow_their_shape():
    kinds = {
        name: [poses.resting_kind(asset, p) for p in poses.stable_poses(asset, 3)]
        for name in library.BUILTINS
        for asset in [library.resolve(name)]
    }
    assert kinds["tube"] == ["lying", "standing"]  # 5 x 20 cm: on its side, on its end
    assert kinds["screwdriver"] == ["lying", "standing"]
    assert kinds["gloves"] == ["flat"]  # 3 cm over its 12 cm width
    assert kinds["duct_tape"] == ["lying", "standing"]  # on its face, on its rim
