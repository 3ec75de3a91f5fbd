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


def test_an_organised_npy_cloud_is_read_pixel_by_pixel_without_its_holes(tmp_path):
    image = np.full((2, 3, 3), np.nan)  # a 2 x 3 depth camera's points, two pixels with a return
    image[0, 1], image[1, 2] = POINTS[0], POINTS[1]
    np.save(tmp_path / "organised.npy", image)
    np.testing.assert_allclose(graspgen.load_cloud(tmp_path / "organised.npy"), POINTS[:2])


def test_an_npy_of_point_records_is_read_by_its_x_y_z_fields(tmp_path):
    # ros_numpy's PointCloud2 arrays: a record per point, colour beside x, y, z, fields in any order
    records = np.zeros(len(POINTS), dtype=[("rgb", "f4"), ("z", "f4"), ("x", "f4"), ("y", "f4")])
    records["x"], records["y"], records["z"] = POINTS.T
    np.save(tmp_path / "records.npy", records)
    np.testing.assert_allclose(graspgen.load_cloud(tmp_path / "records.npy"), POINTS, atol=1e-6)
    np.save(tmp_path / "intensity.npy", np.zeros(3, dtype=[("x", "f4"), ("intensity", "f4")]))
    with pytest.raises(graspgen.CloudFileError, match=r"fields \['x', 'intensity'\]; x, y and z"):
        graspgen.load_cloud(tmp_path / "intensity.npy")


def test_an_npy_whose_header_is_damaged_is_refused(tmp_path):
    np.save(tmp_path / "c.npy", POINTS)
    data = (tmp_path / "c.npy").read_bytes()
    shape = f"{POINTS.shape}".encode()
    (tmp_path / "c.npy").write_bytes(data.replace(shape, shape[:-1] + b" "))  # "(4, 3 "
    with pytest.raises(graspgen.CloudFileError, match=r"not a NumPy \.npy file"):
        graspgen.load_cloud(tmp_path / "c.npy")


@pytest.mark.parametrize(
    ("array", "message"),
    [(POINTS.astype(complex), "holds complex128 values"), (POINTS > 0, "holds bool values")],
)
def test_an_npy_of_values_that_are_no_coordinates_is_refused(tmp_path, array, message):
    np.save(tmp_path / "c.npy", array)
    with pytest.raises(graspgen.CloudFileError, match=message):
        graspgen.load_cloud(tmp_path / "c.npy")


_PCD_XYZ = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 4\n"
_PLY_XYZ = (
    "ply\nformat {} 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
    "property float z\nend_header\n"
)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("c.pcd", (_PCD_XYZ + "DATA ascii\n1 2 3\n4 5 6\n\n7 8 9\n").encode()),
        ("c.pcd", (_PCD_XYZ + "DATA binary\n").encode() + POINTS.astype("<f4").tobytes()),
        ("c.ply", (_PLY_XYZ.format("ascii") + "1 2 3\n4 5 6\n7 8 9\n").encode()),
        (
            "c.ply",
            _PLY_XYZ.format("binary_little_endian").encode() + POINTS.astype("<f4").tobytes(),
        ),
    ],
    ids=["pcd-ascii", "pcd-binary", "ply-ascii", "ply-binary"],
)
def test_a_cloud_holding_fewer_points_than_its_header_declares_is_refused(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(graspgen.CloudFileError, match="its header declares 4 points, it holds 3"):
        graspgen.load_cloud(path)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("missing.ply", None, "no such file"),
        ("c.obj", "v 0 0 0", "unsupported cloud format"),
        ("c.ply", "not a ply", "not a PLY"),
        (
            "c.ply",
            "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n",
            r"the PLY holds no points \(element vertex 0\)",
        ),
        ("c.csv", "a,b\n1,2\n", "expected N x 3"),
        ("c.xyz", "1 2 x\n", "cannot read"),
        ("c.npy", "garbage", "cannot read"),
        ("c.npy", "", r"not a NumPy .npy file \(No data left in file\)"),
        (
            "c.pcd",
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_compressed\n",
            "truncated",
        ),
        (
            "c.pcd",
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_packed\n",
            "binary_packed is not supported",
        ),
    ],
)
def test_bad_files_are_refused(tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(graspgen.CloudFileError, match=message):
        graspgen.load_cloud(path)


def _literal_lzf(raw: bytes) -> bytes:
    """A valid LZF stream of ``raw`` made of literal runs only (32 bytes at most each)."""
    return b"".join(
        bytes([len(raw[i : i + 32]) - 1]) + raw[i : i + 32] for i in range(0, len(raw), 32)
    )


def test_pcd_binary_compressed_reads_fields_one_after_another_and_drops_nan(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(40, 3)).astype("<f4")
    points[[3, 17]] = np.nan  # an organised cloud's pixels without a return
    rgba = np.arange(40, dtype="<u4")
    raw = b"".join(np.ascontiguousarray(points[:, i]).tobytes() for i in range(3)) + rgba.tobytes()
    body = _literal_lzf(raw)
    header = (
        "VERSION 0.7\nFIELDS x y z rgba\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
        "WIDTH 8\nHEIGHT 5\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 40\nDATA binary_compressed\n"
    )
    path = tmp_path / "organised.pcd"
    path.write_bytes(
        header.encode() + np.array([len(body), len(raw)], dtype="<u4").tobytes() + body
    )
    loaded = graspgen.load_cloud(path)
    expected = np.delete(points, [3, 17], axis=0).astype(np.float64)
    np.testing.assert_array_equal(loaded, expected)


def test_the_real_kinect_scene_decodes_to_its_pinhole_grid(kinect_scene):
    """PCL's organised 640 x 480 cloud, read pixel by pixel: each point projects back onto its
    own pixel column and row through one pinhole (what a wrong field layout would break)."""
    points = graspgen.load_cloud(kinect_scene)
    assert 200_000 < len(points) < 307_200 and np.isfinite(points).all()
    assert np.percentile(points[:, 2], 1) > 0.4 and points[:, 2].max() < 4.0  # z forward, m
    from graspgen.io import _read_pcd

    grid = _read_pcd(kinect_scene).reshape(480, 640, 3)
    rows, columns = np.nonzero(np.isfinite(grid).all(axis=2))
    xyz = grid[rows, columns]
    for pixel, ratio in ((columns, xyz[:, 0] / xyz[:, 2]), (rows, xyz[:, 1] / xyz[:, 2])):
        slope, offset = np.polyfit(ratio, pixel, 1)
        assert np.abs(slope * ratio + offset - pixel).max() < 1.0  # within a pixel
        assert 500 < slope < 600  # a Kinect-class focal length in pixels
