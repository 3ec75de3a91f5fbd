"""Reading and writing point-cloud files (.ply, .pcd, .npy, .xyz, .csv) with NumPy alone."""

from __future__ import annotations

import tokenize
from pathlib import Path

import numpy as np

from graspgen import lzf
from graspgen.errors import CloudFileError

SUFFIXES = (".ply", ".pcd", ".npy", ".xyz", ".csv", ".txt")

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_PLY_ORDER = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": ""}
_PCD_TYPES = {
    ("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
    ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8",
}  # fmt: skip


def load_cloud(path: str | Path) -> np.ndarray:
    """Reads the x, y, z of every point of a cloud file as an (N, 3) float64 array.

    Points with a non-finite coordinate (an organised cloud's pixels without a return) are
    left out. A ``.npy`` holds (N, 3+) points or an organised (rows, columns, 3+) image of them,
    as numbers or as records with ``x``, ``y`` and ``z`` fields.

    Raises:
        CloudFileError: the file is missing, unreadable, empty, without a finite point, or of
            an unknown format.
    """
    path = Path(path)
    if path.is_dir():
        raise CloudFileError(f"{path}: a folder; give one cloud file")
    if not path.is_file():
        raise CloudFileError(f"{path}: no such file")
    suffix = path.suffix.lower()
    readers = {".ply": _read_ply, ".pcd": _read_pcd, ".npy": _read_npy}
    reader = readers.get(suffix, _read_text if suffix in SUFFIXES else None)
    if reader is None:
        raise CloudFileError(f"{path}: unsupported cloud format {suffix!r}; use one of {SUFFIXES}")
    try:
        points = reader(path)
    except CloudFileError:
        raise
    except (OSError, ValueError, KeyError, IndexError, UnicodeDecodeError) as exc:
        raise CloudFileError(f"{path}: cannot read as {suffix} ({exc})") from exc
    if points.ndim != 2 or points.shape[1] < 3 or len(points) == 0:
        raise CloudFileError(f"{path}: expected N x 3 coordinates, found shape {points.shape}")
    points = points[:, :3]
    finite = np.isfinite(points).all(axis=1)  # an organised cloud marks missing returns NaN
    if not finite.any():
        raise CloudFileError(f"{path}: none of its {len(points)} points is finite")
    return np.ascontiguousarray(points[finite], dtype=np.float64)


def save_ply(path: str | Path, points: np.ndarray) -> None:
    """Writes an (N, 3) cloud as a binary little-endian PLY of float32 x, y, z."""
    points = np.asarray(points, dtype="<f4").reshape(-1, 3)
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    with open(path, "wb") as stream:
        stream.write(header.encode("ascii"))
        stream.write(points.tobytes())


def _read_npy(path: Path) -> np.ndarray:
    try:
        array = np.load(path, allow_pickle=False)
    except (EOFError, SyntaxError, tokenize.TokenError) as exc:  # empty, or a damaged header
        raise CloudFileError(f"{path}: not a NumPy .npy file ({exc or 'empty'})") from exc
    if array.dtype.names is not None:  # a record per point, as ros_numpy gives a PointCloud2
        if not {"x", "y", "z"} <= set(array.dtype.names):
            raise CloudFileError(
                f"{path}: its points have fields {list(array.dtype.names)}; x, y and z are needed"
            )
        array = np.stack([array[axis] for axis in "xyz"], axis=-1)
    if not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        raise CloudFileError(f"{path}: holds {array.dtype} values, not real coordinates")
    points = array.astype(np.float64)
    if points.ndim == 3:  # an organised cloud, (rows, columns, x y z ...) as a depth camera's
        points = points.reshape(-1, points.shape[2])
    return points


def _read_text(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    rows = [line.replace(",", " ").split() for line in lines if line.strip()]
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # a header line of column names
    return np.array([[float(v) for v in row[:3]] for row in rows], dtype=np.float64)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_ply(path: Path) -> np.ndarray:
    data = path.read_bytes()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise CloudFileError(f"{path}: not a PLY file (no 'ply' magic or no end_header)")
    body_start = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii").splitlines()
    fmt, elements = "", []  # elements: [name, count, [(prop, type)]]
    for line in header:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property" and elements:
            if words[1] == "list":
                elements[-1][2].append((words[-1], None))
            else:
                elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
    if fmt not in _PLY_ORDER:
        raise CloudFileError(f"{path}: unknown PLY format {fmt!r}")
    if not elements or elements[0][0] != "vertex":
        raise CloudFileError(f"{path}: the first PLY element must be 'vertex'")
    _, count, props = elements[0]
    names = [name for name, _ in props]
    if any(kind is None for _, kind in props) or not {"x", "y", "z"} <= set(names):
        raise CloudFileError(f"{path}: PLY vertices need scalar x, y, z properties")
    if count == 0:
        raise CloudFileError(f"{path}: the PLY holds no points (element vertex 0)")
    if fmt == "ascii":
        table = _ascii_rows(path, data[body_start:], count)
        return table[:, [names.index(axis) for axis in "xyz"]]
    dtype = np.dtype([(name, _PLY_ORDER[fmt] + kind) for name, kind in props])
    table = _binary_rows(path, data[body_start:], dtype, count)
    return np.stack([table[axis].astype(np.float64) for axis in "xyz"], axis=1)


def _read_pcd(path: Path) -> np.ndarray:
    data = path.read_bytes()
    fields: dict[str, list[str]] = {}
    offset = 0
    while "DATA" not in fields:
        newline = data.index(b"\n", offset)
        words = data[offset:newline].decode("ascii").split()
        offset = newline + 1
        if words and not words[0].startswith("#"):
            fields[words[0]] = words[1:]
    names = fields["FIELDS"]
    counts = [int(c) for c in fields.get("COUNT", ["1"] * len(names))]
    points = int(fields["POINTS"][0])
    encoding = fields["DATA"][0]
    if not {"x", "y", "z"} <= set(names):
        raise CloudFileError(f"{path}: PCD needs x, y, z fields, has {names}")
    columns = np.cumsum([0, *counts])
    picks = [columns[names.index(axis)] for axis in "xyz"]
    if encoding == "ascii":
        return _ascii_rows(path, data[offset:], points)[:, picks]
    kinds = [_PCD_TYPES[(t, int(s))] for t, s in zip(fields["TYPE"], fields["SIZE"], strict=True)]
    if encoding == "binary_compressed":
        return _pcd_compressed_xyz(path, data[offset:], names, kinds, counts, points)
    if encoding != "binary":
        raise CloudFileError(
            f"{path}: PCD DATA {encoding} is not supported; use ascii, binary or binary_compressed"
        )
    dtype = np.dtype(
        [
            (name, "<" + kind, (count,))
            for name, kind, count in zip(names, kinds, counts, strict=True)
        ]
    )
    table = _binary_rows(path, data[offset:], dtype, points)
    return np.stack([table[axis][:, 0].astype(np.float64) for axis in "xyz"], axis=1)


def _ascii_rows(path: Path, body: bytes, count: int) -> np.ndarray:
    """The first ``count`` non-blank lines of an ASCII body as a float table (a PLY's faces
    after its vertices stay unread)."""
    lines = [line for line in body.decode("ascii").split("\n") if line.strip()][:count]
    if len(lines) < count:
        raise CloudFileError(f"{path}: its header declares {count} points, it holds {len(lines)}")
    return np.array([line.split() for line in lines], dtype=np.float64)


def _binary_rows(path: Path, body: bytes, dtype: np.dtype, count: int) -> np.ndarray:
    """The first ``count`` records of a binary body."""
    if len(body) < count * dtype.itemsize:
        raise CloudFileError(
            f"{path}: its header declares {count} points, it holds {len(body) // dtype.itemsize}"
        )
    return np.frombuffer(body, dtype=dtype, count=count)


def _pcd_compressed_xyz(
    path: Path, body: bytes, names: list[str], kinds: list[str], counts: list[int], points: int
) -> np.ndarray:
    """x, y, z of ``DATA binary_compressed``: two little-endian uint32 sizes (compressed,
    uncompressed), then LZF data that expands to the fields one after another (all points'
    x, then all y, ...), not point by point."""
    if len(body) < 8:
        raise CloudFileError(f"{path}: PCD binary_compressed data is truncated")
    compressed, size = np.frombuffer(body[:8], dtype="<u4")
    try:
        raw = lzf.decompress(body[8 : 8 + int(compressed)], int(size))
    except ValueError as exc:
        raise CloudFileError(f"{path}: corrupt PCD binary_compressed data ({exc})") from exc
    start, columns = 0, {}
    for name, kind, count in zip(names, kinds, counts, strict=True):
        width = np.dtype(kind).itemsize * count * points
        block = np.frombuffer(raw, dtype="<" + kind, count=count * points, offset=start)
        columns[name] = block.reshape(points, count)[:, 0]
        start += width
    return np.stack([columns[axis].astype(np.float64) for axis in "xyz"], axis=1)
