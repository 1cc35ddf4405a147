"""PointCloud2 and cloud files <-> (N, 3) metres: layouts, NaNs, files that are not clouds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from std_msgs.msg import Header

from suture_planner.core.errors import InvalidInputError
from suture_planner.ros.point_clouds import (
    cloud_from_msg,
    cloud_to_msg,
    read_cloud_file,
    write_ply,
)

POINTS = np.random.default_rng(0).uniform(-0.05, 0.05, (120, 3))


@pytest.mark.parametrize("dtype", ["f4", "f8"])
@pytest.mark.parametrize("height", [1, 8])
@pytest.mark.parametrize("rgb", [False, True])
@pytest.mark.parametrize("point_step", [None, 40])
def test_round_trip_of_layouts(dtype, height, rgb, point_step):
    colours = np.arange(len(POINTS), dtype=np.uint32) if rgb else None
    msg = cloud_to_msg(POINTS, Header(frame_id="raven_base"), dtype, height, colours,
                       point_step)
    assert msg.height == height and msg.point_step >= (40 if point_step else 12)
    back = cloud_from_msg(msg)
    tolerance = 1e-7 if dtype == "f4" else 0.0
    np.testing.assert_allclose(back, POINTS, atol=tolerance)


def test_nan_points_of_an_organised_cloud_are_dropped():
    points = POINTS.copy()
    points[[3, 50, 77], 1] = np.nan
    back = cloud_from_msg(cloud_to_msg(points, Header(), "f4", height=10))
    assert len(back) == len(POINTS) - 3 and np.all(np.isfinite(back))


def test_padded_rows_and_big_endian_are_read():
    msg = cloud_to_msg(POINTS, Header(), "f8", height=4)
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(4, -1)
    padded = np.hstack((rows, np.zeros((4, 16), np.uint8)))
    msg.row_step += 16
    msg.data = padded.tobytes()
    np.testing.assert_array_equal(cloud_from_msg(msg), POINTS)
    swapped = np.frombuffer(bytes(cloud_to_msg(POINTS, Header(), "f8").data), ">f8")
    msg = cloud_to_msg(POINTS, Header(), "f8")
    msg.data = np.frombuffer(bytes(msg.data), "<f8").astype(">f8").tobytes()
    msg.is_bigendian = True
    np.testing.assert_array_equal(cloud_from_msg(msg), POINTS)
    assert swapped.size == POINTS.size


def test_malformed_messages_name_the_field():
    msg = cloud_to_msg(POINTS, Header(), "f4")
    msg.fields = [f for f in msg.fields if f.name != "z"]
    with pytest.raises(InvalidInputError, match=r"cloud\.fields.*no z"):
        cloud_from_msg(msg)
    msg = cloud_to_msg(POINTS, Header(), "f4")
    msg.data = bytes(msg.data)[:100]
    with pytest.raises(InvalidInputError, match=r"cloud\.data"):
        cloud_from_msg(msg)


def test_files_in_every_format(tmp_path):
    write_ply(tmp_path / "c.ply", POINTS)
    np.testing.assert_allclose(read_cloud_file(tmp_path / "c.ply"), POINTS, atol=1e-7)
    np.save(tmp_path / "c.npy", POINTS)
    np.testing.assert_array_equal(read_cloud_file(tmp_path / "c.npy"), POINTS)
    from pypcd4 import PointCloud

    PointCloud.from_xyz_points(POINTS.astype(np.float32)).save(tmp_path / "c.pcd")
    np.testing.assert_allclose(read_cloud_file(tmp_path / "c.pcd"), POINTS, atol=1e-7)


def test_files_that_are_not_clouds_are_refused(tmp_path):
    (tmp_path / "bad.ply").write_text("hello")
    with pytest.raises(InvalidInputError, match="cannot read a point cloud"):
        read_cloud_file(tmp_path / "bad.ply")
    np.save(tmp_path / "flat.npy", np.zeros((5, 2)))
    with pytest.raises(InvalidInputError, match="not N x 3"):
        read_cloud_file(tmp_path / "flat.npy")
    with pytest.raises(InvalidInputError, match="not a cloud file"):
        read_cloud_file(tmp_path / "cloud.txt")
    with pytest.raises(InvalidInputError, match="file not found"):
        read_cloud_file(tmp_path / "missing.pcd")


@settings(max_examples=40, deadline=None)
@given(rows=st.integers(1, 6), columns=st.integers(1, 40), dtype=st.sampled_from(["f4", "f8"]),
       padding=st.integers(0, 24), rgb=st.booleans(), seed=st.integers(0, 2 ** 16))
def test_any_layout_round_trips(rows, columns, dtype, padding, rgb, seed):
    points = np.random.default_rng(seed).normal(0.0, 0.05, (rows * columns, 3))
    colours = np.full(len(points), 0xFF8000, dtype=np.uint32) if rgb else None
    step = (12 if dtype == "f4" else 24) + (4 if rgb else 0) + padding
    msg = cloud_to_msg(points, Header(), dtype, rows, colours, step)
    expected = points.astype(dtype).astype(float)
    np.testing.assert_array_equal(cloud_from_msg(msg), expected)
