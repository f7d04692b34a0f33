"""swarmdelay.recording.messages: the numpy <-> CDR encoders against rclpy's serialization and the
independent mcap_ros2 decoder (no ROS graph is started: serialization only)."""
from __future__ import annotations

import numpy as np
import pytest

from swarmdelay.recording import messages as M
from swarmdelay.recording import rosidl
from swarmdelay.recording.topics import STATE_FIELDS, STATE_POINT_STEP

import rclpy.serialization as rclpy_ser

from swarm_monitor import rosmsgs as RM


@pytest.fixture
def swarm():
    rng = np.random.default_rng(7)
    return rng.normal(size=(37, 2)), rng.normal(size=(37, 2))


def _mcap_ros2_decoder(type_name: str):
    from mcap_ros2._dynamic import generate_dynamic
    return generate_dynamic(type_name, rosidl.ros2msg_schema(type_name))[type_name]


@pytest.mark.parametrize("t, sec, nsec", [
    (0.0, 0, 0), (0.01, 0, 10_000_000), (12.34, 12, 340_000_000), (999.99, 999, 990_000_000),
    (1e-9 * 0.4, 0, 0), (1e-9 * 0.6, 0, 1), (-0.25, -1, 750_000_000),
])
def test_stamp_rounds_to_the_nearest_nanosecond(t, sec, nsec):
    assert M.stamp_parts(t) == (sec, nsec)
    assert M.time_to_ns(t) == sec * 10**9 + nsec


def test_snap_times_recovers_the_step_grid():
    dt = 0.01
    k = np.arange(0, 100001, 7)
    t = dt * k
    ns = np.array([M.time_to_ns(x) for x in t])
    assert np.array_equal(M.snap_times(ns, dt), t)
    off = ns + 5000  # 5 us off the grid: kept as stamped
    assert np.allclose(M.snap_times(off, dt, tol=1e-6), off * 1e-9, rtol=0, atol=1e-15)


def test_states_encoding_matches_rclpy(swarm):
    from sensor_msgs.msg import PointCloud2
    r, v = swarm
    data = M.encode_states(3.5, r, v)
    msg = rclpy_ser.deserialize_message(data, PointCloud2)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 500_000_000, "world")
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 37, STATE_POINT_STEP, 37 * STATE_POINT_STEP)
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == list(STATE_FIELDS)
    assert msg.is_dense and not msg.is_bigendian
    pts = np.frombuffer(bytes(msg.data), dtype=M.STATE_DTYPE)
    assert np.array_equal(pts["x"], r[:, 0]) and np.array_equal(pts["vy"], v[:, 1])
    assert np.array_equal(pts["id"], np.arange(37))
    # and the other way: rclpy's bytes through our decoder
    ns, pos, vel, ids = M.decode_states(rclpy_ser.serialize_message(RM.state_cloud_msg(3.5, r, v)))
    assert ns == 3_500_000_000 and np.array_equal(pos, r) and np.array_equal(vel, v)
    assert np.array_equal(ids, np.arange(37))


def test_com_encoding_matches_rclpy():
    from nav_msgs.msg import Odometry
    data = M.encode_com(7.25, np.array([0.1, -0.2]), np.array([0.3, 0.4]), 0.625)
    o = rclpy_ser.deserialize_message(data, Odometry)
    assert (o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z) == (0.1, -0.2, 0.0)
    assert (o.twist.twist.linear.x, o.twist.twist.linear.y) == (0.3, 0.4)
    assert o.pose.covariance[0] == 0.625 and o.pose.pose.orientation.w == 1.0
    ns, R, V, frac = M.decode_com(rclpy_ser.serialize_message(
        RM.com_odometry_msg(7.25, [0.1, -0.2], [0.3, 0.4], 0.625)))
    assert ns == 7_250_000_000 and list(R) == [0.1, -0.2] and list(V) == [0.3, 0.4] and frac == 0.625


def test_poses_point_clock_status_match_rclpy(swarm):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, PoseArray
    from rosgraph_msgs.msg import Clock
    r, v = swarm
    pa = rclpy_ser.deserialize_message(M.encode_poses(1.0, r, v), PoseArray)
    assert len(pa.poses) == 37
    yaw = np.array([2 * np.arctan2(p.orientation.z, p.orientation.w) for p in pa.poses])
    assert np.allclose(np.angle(np.exp(1j * (yaw - np.arctan2(v[:, 1], v[:, 0])))), 0, atol=1e-12)
    assert np.array_equal([p.position.x for p in pa.poses], r[:, 0])
    _, rows = M.decode_poses(rclpy_ser.serialize_message(RM.pose_array_msg(1.0, r, v)))
    assert np.allclose(rows, M.pose_rows(r, v), rtol=0, atol=0)
    ps = rclpy_ser.deserialize_message(M.encode_point(2.5, [1.5, -2.5]), PointStamped)
    assert (ps.point.x, ps.point.y, ps.header.stamp.sec) == (1.5, -2.5, 2)
    c = rclpy_ser.deserialize_message(M.encode_clock(4.75), Clock)
    assert (c.clock.sec, c.clock.nanosec) == (4, 750_000_000)
    assert M.decode_clock(rclpy_ser.serialize_message(RM.clock_msg(4.75))) == 4_750_000_000
    summary = {"state": "ring", "dynamics": "periodic", "lock_period": None, "transient": 5.0,
               "metrics": {"com_f1": 0.2243, "window": [5.0, 10.0], "nan": float("nan")},
               "thresholds": {"rest_speed": 1e-3}}
    d = rclpy_ser.deserialize_message(M.encode_status(9.0, summary), DiagnosticArray)
    assert d.status[0].message == "ring / periodic"
    back = M.summary_from_key_values([(kv.key, kv.value) for kv in d.status[0].values])
    assert back["state"] == "ring" and back["metrics"]["com_f1"] == 0.2243
    # NaN travels as null, as in every JSON summary (one sanitizer: swarmdelay.jsonable)
    assert back["metrics"]["window"] == [5.0, 10.0] and back["metrics"]["nan"] is None
    assert back["thresholds"] == {"rest_speed": 1e-3}
    _, st = M.decode_status(rclpy_ser.serialize_message(RM.status_msg(9.0, summary)))
    assert M.summary_from_key_values(st[0]["values"])["dynamics"] == "periodic"


def test_mcap_ros2_decodes_our_bytes(swarm):
    r, v = swarm
    cloud = _mcap_ros2_decoder("sensor_msgs/msg/PointCloud2")(M.encode_states(0.5, r, v))
    ns, pos, vel, ids = M.states_from_msg(cloud)
    assert ns == 500_000_000 and np.array_equal(pos, r) and np.array_equal(vel, v)
    odo = _mcap_ros2_decoder("nav_msgs/msg/Odometry")(M.encode_com(0.5, r[0], v[0], 0.125))
    ns, R, V, frac = M.com_from_msg(odo)
    assert np.array_equal(R, r[0]) and np.array_equal(V, v[0]) and frac == 0.125


def test_decoder_rejects_garbage():
    from swarmdelay.errors import DataError
    with pytest.raises(DataError, match="CDR"):
        M.decode_com(b"\x00\x00\x00\x00")
    with pytest.raises(DataError, match="truncated"):
        M.decode_states(M.encode_states(0.0, np.zeros((3, 2)), np.zeros((3, 2)))[:60])
