"""Cloud files in every supported format give back the same points; bad files are refused."""

from __future__ import annotations

import numpy as np
import pytest

import graspgen

POINTS = np.array([[0.1, 0.2, 0.3], [-1.0, 2.5, 0.0], [4.0, 5.0, 6.5]])


def test_binary_ply_round_trip(tmp_path):
    path = tmp_path / "c.ply"
    graspgen.save_ply(path, POINTS)
    np.testing.assert_allclose(graspgen.load_cloud(path), POINTS, atol=1e-6)


def test_ascii_ply_with_extra_properties_and_faces(tmp_path):
    path = tmp_path / "c.ply"
    body = "\n".join(f"{r} {x} {y} {z}" for r, (x, y, z) in zip([7, 8, 9], POINTS, strict=True))
    path.write_text(
        "ply\nformat ascii 1.0\ncomment hand-written\nelement vertex 3\nproperty uchar red\n"
        "property float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        f"{body}\n3 0 1 2\n"
    )
    np.testing.assert_allclose(graspgen.load_cloud(path), POINTS)


def test_big_endian_double_ply(tmp_path):
    path = tmp_path / "c.ply"
    header = (
        "ply\nformat binary_big_endian 1.0\nelement vertex 3\n"
        "property double x\nproperty double y\nproperty double z\nend_header\n"
    )
    path.write_bytes(header.encode() + POINTS.astype(">f8").tobytes())
    np.testing.assert_allclose(graspgen.load_cloud(path), POINTS)


def test_pcd_ascii_and_binary(tmp_path):
    header = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
        "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\n"
    )
    ascii_path = tmp_path / "a.pcd"
    ascii_path.write_text(
        header + "DATA ascii\n" + "\n".join(f"{x} {y} {z} 0" for x, y, z in POINTS)
    )
    np.testing.assert_allclose(graspgen.load_cloud(ascii_path), POINTS)
    table = np.zeros(3, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    table["x"], table["y"], table["z"] = POINTS.T
    binary_path = tmp_path / "b.pcd"
    binary_path.write_bytes((header + "DATA binary\n").encode() + table.tobytes())
    np.testing.assert_allclose(graspgen.load_cloud(binary_path), POINTS, atol=1e-6)


def test_npy_xyz_and_csv_with_header(tmp_path):
    np.save(tmp_path / "c.npy", POINTS)
    (tmp_path / "c.xyz").write_text("\n".join(" ".join(map(str, p)) for p in POINTS))
    (tmp_path / "c.csv").write_text(
        "x,y,z,intensity\n" + "\n".join(f"{x},{y},{z},1" for x, y, z in POINTS)
    )
    for name in ("c.npy", "c.xyz", "c.csv"):
        np.testing.assert_allclose(graspgen.load_cloud(tmp_path / name), POINTS)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("missing.ply", None, "no such file"),
        ("c.obj", "v 0 0 0", "unsupported cloud format"),
        ("c.ply", "not a ply", "not a PLY"),
        ("c.csv", "a,b\n1,2\n", "expected N x 3"),
        ("c.xyz", "1 2 x\n", "cannot read"),
        ("c.npy", "garbage", "cannot read"),
        (
            "c.pcd",
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_compressed\n",
            "not supported",
        ),
    ],
)
def test_bad_files_are_refused(tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(graspgen.CloudFileError, match=message):
        graspgen.load_cloud(path)
