"""``graspeval objects``: listing, building, and one-line refusals."""

from __future__ import annotations

import json

import mujoco
import pandas as pd
import pytest
import trimesh

from eval.cli import main


def test_list_names_every_builtin(capsys):
    assert main(["objects", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("tube", "screwdriver", "gloves", "duct_tape", "adversarial"):
        assert name in out
    with pytest.raises(SystemExit) as exit_info:
        main(["objects", "list", "--bogus"])
    assert exit_info.value.code == 2  # refused by the subcommand that met it, in one line
    assert capsys.readouterr().err == (
        "graspeval objects list: error: unrecognized arguments: --bogus (see --help)\n"
    )
    for argv, meant in ((["objects", "lst"], "list"), (["runx"], "run")):
        with pytest.raises(SystemExit):
            main(argv)
        assert capsys.readouterr().err.endswith(f"(did you mean '{meant}'?) (see --help)\n")


def test_list_of_items_prints_the_objects_a_run_of_them_takes(tmp_path, capsys):
    from eval.config import RunConfig

    for name in ("b_box", "a_ball"):
        (tmp_path / name).mkdir()
        trimesh.creation.box([0.05, 0.04, 0.03]).export(tmp_path / name / "textured.obj")
    (tmp_path / "a_ball" / "notes.txt").write_text("not a mesh")
    spec = tmp_path / "set.csv"
    spec.write_text("path,mass\nb_box/textured.obj,0.2\n")
    items = [str(tmp_path / "a_ball"), str(spec), "tube#friction=0.3"]
    assert main(["objects", "list", *items]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        f"{'a_ball_textured':28s} {tmp_path / 'a_ball' / 'textured.obj'}",
        f"{'b_box_textured':28s} {tmp_path / 'b_box' / 'textured.obj'}#mass=0.2",
        f"{'tube':28s} tube#friction=0.3",
        "3 objects",
    ]
    assert [line.split()[1] for line in lines[:3]] == list(RunConfig(objects=tuple(items)).objects)
    # what a run refuses, the list refuses in the same words
    assert (
        main(["objects", "list", str(tmp_path / "a_ball"), str(tmp_path / "*/textured.obj")]) == 2
    )
    assert "textured.obj is named twice" in capsys.readouterr().err


def test_list_draws_the_pybullet_sample_a_run_of_the_same_seed_draws(capsys):
    pytest.importorskip("pybullet_data")
    from eval.config import RunConfig

    assert main(["objects", "list", "pybullet:3", "--seed", "7"]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines()[:-1]]
    assert listed == list(RunConfig(objects=("pybullet:3",), seed=7).objects)


def test_build_prints_hulls_vertices_and_mass(capsys, tmp_path):
    cube = tmp_path / "cube.obj"
    trimesh.creation.box([0.05, 0.04, 0.03]).export(cube)
    assert main(["objects", "build", "tube", str(cube), "--mass", "0.3"]) == 0
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()[1:]}
    assert set(rows) == {"tube", "cube"}
    hulls, max_vertices, mass = int(rows["cube"][1]), int(rows["cube"][2]), float(rows["cube"][3])
    assert hulls == 1 and max_vertices == 8 and mass == pytest.approx(0.3)


def test_build_expands_a_folder(capsys, tmp_path):
    for i, size in enumerate((0.03, 0.05)):
        trimesh.creation.icosphere(radius=size).export(tmp_path / f"ball_{i}.stl")
    (tmp_path / "notes.txt").write_text("not a mesh")
    assert main(["objects", "build", str(tmp_path)]) == 0
    assert {"ball_0", "ball_1"} <= {
        line.split()[0] for line in capsys.readouterr().out.splitlines()
    }


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "no such mesh file"), ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "degenerate")],
)
def test_bad_mesh_gives_one_line_and_exit_code_2(tmp_path, capsys, content, message):
    path = tmp_path / "bad.obj"
    if content is not None:
        path.write_text(content)
    assert main(["objects", "build", str(path)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--scale", "-0.001"], "scale must be positive and finite, got -0.001"),
        (["--mass", "nan"], "mass must be positive and finite, got nan"),
        (["--friction", "inf"], "friction must be positive and finite, got inf"),
        (["--decompose-timeout", "inf"], "timeout must be positive seconds up to 86400 (a day)"),
        (["--decompose-timeout", "1e12"], "up to 86400 (a day), got 1000000000000.0"),  # overflow
        (["--export", "{cube}/under_a_file"], "--export {cube}/under_a_file: {cube} is a file;"),
    ],
)
def test_objects_build_refuses_bad_flags_before_any_object(tmp_path, capsys, flags, message):
    cube = tmp_path / "cube.stl"
    trimesh.creation.box([0.05, 0.04, 0.03]).export(cube)
    flags = [flag.format(cube=cube) for flag in flags]
    assert main(["objects", "build", str(cube), *flags]) == 2
    captured = capsys.readouterr()
    assert "hulls" not in captured.out  # refused before the table's first row
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and message.format(cube=cube) in err[0]


def test_objects_build_of_only_unbuildable_objects_prints_their_errors_alone(tmp_path, capsys):
    missing = tmp_path / "missing.stl"
    assert main(["objects", "build", str(missing)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # no table header over no rows
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and f"{missing}: no such mesh file" in err[0]


def test_run_takes_a_folder_of_meshes_in_millimetres_with_their_mass(tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box([60.0, 30.0, 25.0]).export(folder / "block_mm.stl")  # millimetres
    (folder / "README.txt").write_text("not a mesh")
    out = tmp_path / "run"
    args = ["run", "--objects", str(folder), "--scale", "0.001", "--mass", "0.12", "--poses", "1",
            "--reps", "1", "--methods", "denoun", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["objects"] == [str(folder / "block_mm.stl")]
    assert (manifest["config"]["scale"], manifest["config"]["mass"]) == (0.001, 0.12)
    rows = pd.read_parquet(out / "trials.parquet")
    assert rows["object"].tolist() == [str(folder / "block_mm.stl")]
    assert rows["grasp_kind"].iloc[0] in ("top", "side")  # a 6 x 3 x 2.5 cm block was seen


def test_objects_build_exports_mjcf_that_mujoco_loads(tmp_path, capsys):
    import mujoco

    assert main(["objects", "build", "screwdriver", "--export", str(tmp_path)]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "screwdriver.xml"))
    assert model.body("object").mass[0] == pytest.approx(0.12)  # the built-in's mass (kg)
    assert "wrote MJCF" in capsys.readouterr().out
    (tmp_path / "file").write_text("")
    assert main(["objects", "build", "tube", "--export", str(tmp_path / "file")]) == 2
    assert capsys.readouterr().err == (  # named by the subcommand that refused it
        f"graspeval objects build: error: --export {tmp_path / 'file'}: {tmp_path / 'file'} is "
        "a file; give a folder\n"
    )


def test_a_glob_names_a_ycb_style_tree_of_objects(tmp_path, capsys):
    for name, size in (("002_can", 0.03), ("003_box", 0.05)):
        (tmp_path / name).mkdir()
        trimesh.creation.box([size, 0.04, 0.03]).export(tmp_path / name / "textured.obj")
        (tmp_path / name / "texture.png").write_bytes(b"not a mesh")
    pattern = str(tmp_path / "*" / "textured.obj")
    assert main(["objects", "build", pattern, "--export", str(tmp_path / "mjcf")]) == 0
    assert [line.split()[0] for line in capsys.readouterr().out.splitlines()[1:3]] == [
        "002_can_textured", "003_box_textured",
    ]  # fmt: skip
    widths = {  # each object its own file: neither overwrote the other
        path.stem: mujoco.MjModel.from_xml_path(str(path)).geom_rbound.max()
        for path in (tmp_path / "mjcf").glob("*.xml")
    }
    assert set(widths) == {"002_can_textured", "003_box_textured"}
    assert widths["002_can_textured"] < widths["003_box_textured"]
    assert main(["objects", "build", str(tmp_path / "*" / "*.stl")]) == 2
    assert "the pattern matches no mesh or URDF file" in capsys.readouterr().err


def test_run_takes_an_object_spec_file_with_each_objects_own_values(tmp_path):
    trimesh.creation.box([60.0, 30.0, 25.0]).export(tmp_path / "block_mm.stl")
    spec = tmp_path / "dataset.toml"
    spec.write_text('[[objects]]\npath = "block_mm.stl"\nscale = 0.001\nmass = 0.12\n'
                    '[[objects]]\nname = "tube"\nfriction = 0.3\n')  # fmt: skip
    out = tmp_path / "run"
    args = ["run", "--objects", str(spec), "--poses", "1", "--reps", "1", "--methods", "denoun",
            "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    block = f"{tmp_path / 'block_mm.stl'}#scale=0.001,mass=0.12"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["objects"] == [block, "tube#friction=0.3"]
    rows = pd.read_parquet(out / "trials.parquet")
    assert rows["object"].tolist() == [block, "tube#friction=0.3"]
    assert rows["object_mass"].tolist() == [0.12, 0.04]  # the block's own mass, the tube's
    # The entries' commas survive the command line and the manifest: the report's sheets and a
    # run from the manifest rebuild the same objects.
    assert main(["report", str(out)]) == 0
    again = tmp_path / "again"
    assert main(["run", "--config", str(out / "manifest.json"), "--out", str(again)]) == 0
    flags = ["run", "--objects", f"{block},tube#friction=0.3", "--poses", "1", "--reps", "1",
             "--methods", "denoun", "--out", str(tmp_path / "flags")]  # fmt: skip
    assert main(flags) == 0
    for other in (again, tmp_path / "flags"):
        assert pd.read_parquet(other / "trials.parquet")[["object", "object_mass"]].equals(
            rows[["object", "object_mass"]]
        )


def test_a_path_holding_commas_is_one_object_of_the_objects_flag(tmp_path):
    from eval.configargs import parse_value

    folder = tmp_path / "scans, red"
    folder.mkdir()
    trimesh.creation.box([0.05, 0.04, 0.03]).export(folder / "cup,2.stl")
    cup = str(folder / "cup,2.stl")
    objects = parse_value(f"tube,{cup}#mass=0.2,scale=1.1,gloves", tuple[str, ...], "objects")
    assert objects == ("tube", f"{cup}#mass=0.2,scale=1.1", "gloves")
    # a comma between names that are no path together still parts them
    assert parse_value(f"{folder},tube", tuple[str, ...], "objects") == (str(folder), "tube")
    out = tmp_path / "run"
    args = ["run", "--objects", f"{cup}#mass=0.2,tube", "--poses", "1", "--reps", "1",
            "--methods", "denoun", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    rows = pd.read_parquet(out / "trials.parquet")
    assert rows["object"].tolist() == [f"{cup}#mass=0.2", "tube"]
    assert rows["object_mass"].tolist() == [0.2, 0.04]


def test_build_draws_the_pybullet_sample_a_run_of_the_same_seed_draws(capsys):
    pytest.importorskip("pybullet_data")
    from eval.config import RunConfig

    assert main(["objects", "build", "pybullet:2", "--seed", "5"]) == 0
    built = [line.split()[0] for line in capsys.readouterr().out.splitlines()[1:]]
    assert built == list(RunConfig(objects=("pybullet:2",), seed=5).objects)
    assert built != list(RunConfig(objects=("pybullet:2",), seed=0).objects)


def test_a_dataset_built_on_two_workers_gives_the_rows_one_process_gives(tmp_path, capsys):
    for i in range(9):  # more than DATASET_OBJECTS, so the workers build them
        trimesh.creation.box([0.02 + 0.005 * i, 0.04, 0.03]).export(tmp_path / f"box_{i}.stl")
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")

    def rows(workers: str) -> tuple[dict[str, list[str]], list[str]]:
        assert main(["objects", "build", str(tmp_path), "--workers", workers]) == 2
        out, err = capsys.readouterr()
        table = {line.split()[0]: line.split()[1:5] for line in out.splitlines()[1:]}
        return table, [line for line in err.splitlines() if "error" in line]

    serial, parallel = rows("1"), rows("2")
    assert parallel == serial
    assert len(serial[0]) == 9 and float(serial[0]["box_8"][2]) > float(serial[0]["box_0"][2])
    assert len(serial[1]) == 1 and "broken.obj" in serial[1][0] and "degenerate" in serial[1][0]
