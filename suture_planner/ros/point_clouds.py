"""Point clouds in and out: ``sensor_msgs/PointCloud2`` and PLY, PCD and ``.npy`` files <-> an
(N, 3) array of x, y, z in metres (SI, as the messages carry them).

The message is read through a numpy structured dtype built from its fields (any point_step,
any extra fields such as rgb, float32 or float64 coordinates, either byte order, organised or
not, rows padded to row_step); points with a non-finite coordinate are dropped. Files are read
with ``plyfile`` (PLY) and ``pypcd4`` (PCD). Errors name the field or file and the reason.
Conversion to the planner's mm is in :mod:`suture_planner.ros.conversions`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from suture_planner.core.errors import InvalidInputError

#: PointField datatypes and their numpy types.
DATATYPES = {PointField.INT8: "i1", PointField.UINT8: "u1", PointField.INT16: "i2",
             PointField.UINT16: "u2", PointField.INT32: "i4", PointField.UINT32: "u4",
             PointField.FLOAT32: "f4", PointField.FLOAT64: "f8"}
CLOUD_SUFFIXES = (".ply", ".pcd", ".npy")


def _dtype(msg: PointCloud2, field: str) -> np.dtype:
    names, formats, offsets = [], [], []
    order = ">" if msg.is_bigendian else "<"
    for item in msg.fields:
        if item.datatype not in DATATYPES:
            raise InvalidInputError(f"{field}.fields[{item.name}]",
                                    f"unknown datatype {item.datatype}")
        kind = order + DATATYPES[item.datatype]
        names.append(item.name)
        formats.append(kind if item.count <= 1 else (kind, (item.count,)))
        offsets.append(item.offset)
    missing = [axis for axis in "xyz" if axis not in names]
    if missing:
        raise InvalidInputError(f"{field}.fields", f"has no {', '.join(missing)} field "
                                                   f"(fields: {names})")
    for axis in "xyz":
        kind = formats[names.index(axis)]
        if not isinstance(kind, str) or kind[1:] not in ("f4", "f8"):
            raise InvalidInputError(f"{field}.fields[{axis}]", "must be one FLOAT32 or FLOAT64")
    try:
        return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                         "itemsize": msg.point_step})
    except ValueError as error:
        raise InvalidInputError(f"{field}.point_step", f"does not hold the fields: {error}"
                                ) from None


def cloud_from_msg(msg: PointCloud2, field: str = "cloud") -> np.ndarray:
    """The finite points (N, 3) of a PointCloud2, in its frame, metres."""
    dtype = _dtype(msg, field)
    width, height = int(msg.width), int(msg.height)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    row_bytes = width * msg.point_step
    needed = (height - 1) * msg.row_step + row_bytes if height else 0
    if msg.row_step < row_bytes or len(data) < needed:
        raise InvalidInputError(f"{field}.data", f"holds {len(data)} bytes, too few for "
                                f"{height} x {width} points of {msg.point_step} bytes "
                                f"(row_step {msg.row_step})")
    if height == 0 or width == 0:
        return np.zeros((0, 3))
    rows = np.lib.stride_tricks.as_strided(data, (height, row_bytes), (msg.row_step, 1))
    points = np.ascontiguousarray(rows).view(dtype).reshape(-1)
    xyz = np.column_stack([points[axis].astype(float) for axis in "xyz"])
    return xyz[np.all(np.isfinite(xyz), axis=1)]


def cloud_to_msg(points_m: np.ndarray, header: Header, dtype: str = "f4",
                 height: int = 1, rgb: np.ndarray | None = None,
                 point_step: int | None = None) -> PointCloud2:
    """A PointCloud2 of ``points_m`` (N, 3): x, y, z as ``dtype`` (f4 or f8), an optional
    rgb field (UINT32), ``height`` rows (organised when > 1), ``point_step`` padded if given."""
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    size = np.dtype(dtype).itemsize
    names, formats, offsets = ["x", "y", "z"], [dtype] * 3, [0, size, 2 * size]
    if rgb is not None:
        names.append("rgb")
        formats.append("u4")
        offsets.append(3 * size)
    itemsize = max(point_step or 0, offsets[-1] + np.dtype(formats[-1]).itemsize)
    layout = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                       "itemsize": itemsize})
    array = np.zeros(len(points), dtype=layout)
    for k, axis in enumerate("xyz"):
        array[axis] = points[:, k]
    if rgb is not None:
        array["rgb"] = rgb
    code = {"f4": PointField.FLOAT32, "f8": PointField.FLOAT64}[dtype]
    fields = [PointField(name=n, offset=o, datatype=code, count=1)
              for n, o in zip(names[:3], offsets[:3], strict=True)]
    if rgb is not None:
        fields.append(PointField(name="rgb", offset=offsets[3], datatype=PointField.UINT32,
                                 count=1))
    if len(points) % height:
        raise InvalidInputError("height", f"{len(points)} points do not fill {height} rows")
    width = len(points) // height
    return PointCloud2(header=header, height=height, width=width, fields=fields,
                       is_bigendian=False, point_step=itemsize, row_step=itemsize * width,
                       data=array.tobytes(), is_dense=bool(np.all(np.isfinite(points))))


def read_cloud_file(path: str | Path) -> np.ndarray:
    """The finite points (N, 3, metres) of a PLY, PCD or ``.npy`` file (N x 3, or x/y/z
    fields); InvalidInputError on ``cloud`` names the file and what is wrong with it."""
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InvalidInputError("cloud", f"{path}: not a cloud file (expected "
                                         f"{', '.join(CLOUD_SUFFIXES)})")
    if not file.is_file():
        raise InvalidInputError("cloud", f"file not found: {path}")
    try:
        if suffix == ".ply":
            from plyfile import PlyData

            vertex = PlyData.read(str(file))["vertex"]
            points = np.column_stack([np.asarray(vertex[axis], dtype=float) for axis in "xyz"])
        elif suffix == ".pcd":
            from pypcd4 import PointCloud

            points = np.asarray(PointCloud.from_path(file).numpy(("x", "y", "z")), dtype=float)
        else:
            array = np.load(file, allow_pickle=False)
            if array.dtype.names:
                points = np.column_stack([array[axis].astype(float).ravel() for axis in "xyz"])
            else:
                points = np.asarray(array, dtype=float).reshape(-1, array.shape[-1])
                if array.shape[-1] != 3:
                    raise ValueError(f"holds an array of shape {array.shape}, not N x 3")
    except Exception as error:  # the readers raise many kinds; all mean "not a cloud"
        raise InvalidInputError("cloud", f"{path}: cannot read a point cloud: {error}"
                                ) from None
    return points[np.all(np.isfinite(points), axis=1)]


def write_ply(path: str | Path, points_m: np.ndarray) -> None:
    """Write the points (N, 3, metres) as a binary PLY file of float32 vertices."""
    from plyfile import PlyData, PlyElement

    points = np.asarray(points_m, dtype=float)
    vertex = np.zeros(len(points), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    for k, axis in enumerate("xyz"):
        vertex[axis] = points[:, k]
    PlyData([PlyElement.describe(vertex, "vertex")]).write(str(path))
