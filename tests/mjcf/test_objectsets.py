"""Object sets: spec files (TOML and CSV) with each object's own values, entries and errors."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from mjcf import library
from mjcf.errors import ObjectError
from mjcf.objectsets import distinct_names, expand, join_entry, split_entry


@pytest.fixture
def dataset(tmp_path):
    """A user's dataset: a block modelled in millimetres, under its own folder."""
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box([60.0, 30.0, 20.0]).export(tmp_path / "meshes" / "block.stl")
    return tmp_path


def _assets(entries):
    return [library.resolve(entry) for entry in entries]


def test_a_toml_spec_gives_each_object_its_own_values(dataset):
    spec = dataset / "objects.toml"
    spec.write_text(
        '[[objects]]\npath = "meshes/block.stl"\nscale = 0.001\nmass = 0.2\nreflectivity = 0.3\n'
        '[[objects]]\nname = "tube"\nfriction = 0.9\n'
    )
    entries = expand([str(spec)])
    assert entries == [
        f"{dataset / 'meshes' / 'block.stl'}#scale=0.001,mass=0.2,reflectivity=0.3",
        "tube#friction=0.9",
    ]
    block, tube = _assets(entries)
    np.testing.assert_allclose(np.sort(block.extents), [0.02, 0.03, 0.06], atol=1e-9)
    assert (block.mass, block.reflectivity) == (0.2, 0.3)
    assert tube.friction == 0.9 and library.resolve("tube").friction == 0.6  # its own wins


def test_a_csv_spec_says_the_same(dataset):
    spec = dataset / "objects.csv"
    spec.write_text("path,name,scale,mass,friction,reflectivity\nmeshes/block.stl,,0.001,0.2,,\n")
    (block,) = _assets(expand([str(spec)]))
    assert block.mass == 0.2 and block.friction == 0.5  # no friction given: the default
    assert block.extents.max() == pytest.approx(0.06)


@pytest.mark.parametrize(
    "saved",
    [
        "\ufeffpath,scale,mass\nmeshes/block.stl,0.001,0.2\n",  # Excel's UTF-8: a byte-order mark
        "path;scale;mass\r\nmeshes/block.stl;0.001;0.2\r\n",  # a semicolon locale's
        "path\tscale\tmass\nmeshes/block.stl\t0.001\t0.2\n",
        "Path, Scale ,MASS\nmeshes/block.stl,0.001,0.2\n",  # a header written by hand
    ],
)
def test_a_csv_spec_saved_by_a_spreadsheet_reads_the_same(dataset, saved):
    spec = dataset / "objects.csv"
    spec.write_bytes(saved.encode("utf-8"))
    assert expand([str(spec)]) == [f"{dataset / 'meshes' / 'block.stl'}#scale=0.001,mass=0.2"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '[[objects]]\npath = "meshes/block.stl"\ncolour = "red"\n',
            "unknown fields ['colour']; the fields are path, name, scale",
        ),
        ("[[objects]]\nscale = 0.001\n", "needs a path or a name"),
        ('[[objects]]\nname = "tube"\nmass = -1\n', "mass out of range"),
        ('[[objects]]\nname = "tube"\nscale = inf\n', "scale out of range (inf)"),
        ("title = 'nothing'\n", "lists no object"),
        ('[[objects]]\nname = "tube"\nmass = "heavy"\n', "mass must be a number, got 'heavy'"),
        ('[[objects]]\npath = "tube"\n', "'tube' is a name, not a file: write it as name"),
        ('objects = "tube"\n', "objects must be [[objects]] tables"),
        ('[objects]\nname = "tube"\n', "objects must be [[objects]] tables"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_entry(dataset, text, message):
    spec = dataset / "bad.toml"
    spec.write_text(text)
    with pytest.raises(ObjectError) as error:
        expand([str(spec)])
    assert message in str(error.value) and str(spec) in str(error.value)


def test_a_csv_row_with_more_values_than_fields_is_refused(dataset):
    spec = dataset / "objects.csv"
    spec.write_text("path,scale\nmeshes/block.stl,0.001,0.2\n")
    with pytest.raises(ObjectError, match="row 1 has more values than the header has fields"):
        expand([str(spec)])


def test_entries_round_trip_and_refuse_unknown_values():
    entry = join_entry("tube", {"mass": 0.1, "scale": 2.0})
    assert entry == "tube#scale=2,mass=0.1"
    assert split_entry(entry) == ("tube", {"scale": 2.0, "mass": 0.1})
    with pytest.raises(ObjectError, match="unknown object value 'colour'"):
        split_entry("tube#colour=1")


def test_a_path_holding_a_hash_keeps_it_and_its_values_follow_the_last(dataset):
    part = dataset / "meshes" / "part#2.stl"
    (dataset / "meshes" / "block.stl").rename(part)
    assert split_entry(str(part)) == (str(part), {})
    assert split_entry(f"{part}#mass=0.2") == (str(part), {"mass": 0.2})
    assert expand([f"{dataset / 'meshes'}#scale=0.001"]) == [f"{part}#scale=0.001"]
    assert library.resolve(f"{part}#scale=0.001").extents.max() == pytest.approx(0.06)


def test_a_folder_is_read_with_its_subfolders_and_what_is_no_mesh_file_ignored(dataset):
    (dataset / "meshes" / "more").mkdir()
    trimesh.creation.icosphere().export(dataset / "meshes" / "more" / "ball.obj")
    (dataset / "meshes" / "README.txt").write_text("not a mesh")
    (dataset / "meshes" / "moved.obj").symlink_to(dataset / "gone.obj")  # a link to nothing
    (dataset / "meshes" / "export.obj").mkdir()  # a folder named like a mesh
    (dataset / "meshes" / "more" / "up").symlink_to("..")  # a link loop
    meshes = [str(dataset / "meshes" / "block.stl"), str(dataset / "meshes/more/ball.obj")]
    assert expand([str(dataset / "meshes")]) == meshes
    assert expand([str(dataset / "meshes" / "*")]) == meshes[:1]


def test_a_pybullet_sample_is_drawn_by_the_seed():
    pytest.importorskip("pybullet_data")
    twenty = expand(["pybullet:20"], seed=3)
    assert twenty == expand(["pybullet:20"], seed=3) != expand(["pybullet:20"], seed=4)
    assert len(set(twenty)) == 20 and twenty == sorted(twenty)
    assert all(library.objectsets.PYBULLET_NAME.match(name) for name in twenty)
    everything = expand(["pybullet:all"])
    assert len(everything) == 1000 and set(twenty) <= set(everything)
    for count in ("1001", "0", "-1"):
        with pytest.raises(ObjectError, match="ask for 1 to 1000"):
            expand([f"pybullet:{count}"])
    with pytest.raises(ObjectError, match="the seed must be 0 or more, got -3"):
        expand(["pybullet:20"], seed=-3)  # random.Random would draw by it; the run refuses it


def test_a_set_gives_its_values_to_each_object_and_a_spec_entry_keeps_its_own(dataset):
    (dataset / "meshes" / "wedge.obj").write_text(
        "v 0 0 0\nv 40 0 0\nv 0 40 0\nv 0 0 40\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    in_mm = expand([f"{dataset / 'meshes'}#scale=0.001,friction=0.8"])
    assert in_mm == [
        f"{dataset / 'meshes' / 'block.stl'}#scale=0.001,friction=0.8",
        f"{dataset / 'meshes' / 'wedge.obj'}#scale=0.001,friction=0.8",
    ]
    block, wedge = _assets(in_mm)
    assert block.extents.max() == pytest.approx(0.06) and wedge.extents.max() == pytest.approx(0.04)
    assert block.friction == wedge.friction == 0.8
    assert expand([f"{dataset}/meshes/*.obj#mass=0.1"]) == [
        f"{dataset / 'meshes' / 'wedge.obj'}#mass=0.1"
    ]
    spec = dataset / "objects.toml"
    spec.write_text('[[objects]]\npath = "meshes/block.stl"\nscale = 0.002\n')
    assert expand([f"{spec}#scale=0.001,mass=0.2"]) == [
        f"{dataset / 'meshes' / 'block.stl'}#scale=0.002,mass=0.2"
    ]


def test_a_pybullet_sample_gives_its_values_to_each_object():
    pytest.importorskip("pybullet_data")
    plain = expand(["pybullet:3"], seed=1)
    assert expand(["pybullet:3#friction=0.8"], seed=1) == [f"{n}#friction=0.8" for n in plain]


def test_a_spec_entry_may_name_a_folder_and_a_spec_may_not_name_itself(dataset):
    spec = dataset / "objects.csv"
    spec.write_text("path,scale\nmeshes,0.001\n")
    (block,) = _assets(expand([str(spec)]))
    assert block.extents.max() == pytest.approx(0.06)
    loop = dataset / "loop.toml"
    loop.write_text('[[objects]]\npath = "loop.toml"\n')
    with pytest.raises(ObjectError, match="the object spec names itself"):
        expand([str(loop)])


@pytest.mark.parametrize(
    ("items", "names"),
    [
        (["tube", "ycb/002_can/textured.obj", "ycb/003_box/textured.obj"],
         ["tube", "002_can_textured", "003_box_textured"]),
        (["a/x/m.stl", "b/x/m.stl", "c.obj"], ["a_x_m", "b_x_m", "c"]),
        (["block.stl#scale=0.001", "block.stl#scale=0.002"], ["block", "block_2"]),
        (["d/cup.obj#mass=0.2", "e/cup.obj"], ["d_cup", "e_cup"]),
    ],
)  # fmt: skip
def test_each_object_gets_a_name_no_other_has(items, names):
    assert distinct_names(items) == names
