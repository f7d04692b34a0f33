"""Core arrays -> rclpy message objects of the topic contract.

The ROS side of :mod:`swarmdelay.recording.messages` (which builds the same messages as CDR
bytes without ROS): bulk fields are filled from buffers (``PointCloud2.data`` from bytes),
never element by element, except ``PoseArray.poses``, an array of nested messages by
definition. Used as the independent reference of the byte encoders and by anything that
wants message objects rather than bytes.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, Pose, PoseArray, Quaternion
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from swarmdelay.recording.messages import (STATUS_HARDWARE_ID, STATUS_NAME, _status_message, pose_rows,
                                           stamp_parts, state_points, summary_key_values)
from swarmdelay.recording.topics import FRAME_ID, STATE_FIELDS, STATE_POINT_STEP


def stamp_msg(t: float):
    """``builtin_interfaces.msg.Time`` of simulated time ``t`` (see module doc)."""
    sec, nsec = stamp_parts(t)
    return Time(sec=sec, nanosec=nsec)


def _header(t: float):
    return Header(stamp=stamp_msg(t), frame_id=FRAME_ID)


def clock_msg(t: float):
    """``rosgraph_msgs.msg.Clock``."""
    return Clock(clock=stamp_msg(t))


def state_cloud_msg(t: float, positions: np.ndarray, velocities: np.ndarray,
                    ids: np.ndarray | None = None):
    """``sensor_msgs.msg.PointCloud2`` of the swarm, data filled from one buffer."""
    pts = state_points(positions, velocities, ids)
    msg = PointCloud2()
    msg.header = _header(t)
    msg.height, msg.width = 1, len(pts)
    msg.fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in STATE_FIELDS]
    msg.is_bigendian = False
    msg.point_step = STATE_POINT_STEP
    msg.row_step = STATE_POINT_STEP * len(pts)
    msg.data = pts.tobytes()
    msg.is_dense = True
    return msg


def com_odometry_msg(t: float, com: np.ndarray, com_velocity: np.ndarray,
                     delayed_fraction: float = float("nan")):
    """``nav_msgs.msg.Odometry`` of the centre of mass (see :func:`encode_com`)."""
    msg = Odometry()
    msg.header = _header(t)
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(com[0]), float(com[1])
    cov = np.zeros(36)
    cov[0] = delayed_fraction
    msg.pose.covariance = cov
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = float(com_velocity[0]), float(com_velocity[1])
    return msg


def point_stamped_msg(t: float, point: np.ndarray):
    """``geometry_msgs.msg.PointStamped``."""
    p = [float(x) for x in point] + [0.0] * (3 - len(point))
    return PointStamped(header=_header(t), point=Point(x=p[0], y=p[1], z=p[2]))


def pose_array_msg(t: float, positions: np.ndarray, velocities: np.ndarray):
    """``geometry_msgs.msg.PoseArray`` (element by element: ~40 us per pose; prefer
    :func:`encode_poses` and publishing the bytes)."""
    rows = pose_rows(positions, velocities).tolist()
    msg = PoseArray(header=_header(t))
    msg.poses = [Pose(position=Point(x=r[0], y=r[1], z=r[2]),
                      orientation=Quaternion(x=r[3], y=r[4], z=r[5], w=r[6])) for r in rows]
    return msg


def status_msg(t: float, summary: Mapping[str, Any]):
    """``diagnostic_msgs.msg.DiagnosticArray`` of an ``analyze_run`` summary."""
    level, text = _status_message(summary)
    status = DiagnosticStatus(level=bytes([level]), name=STATUS_NAME, message=text,
                              hardware_id=STATUS_HARDWARE_ID,
                              values=[KeyValue(key=k, value=v) for k, v in summary_key_values(summary)])
    return DiagnosticArray(header=_header(t), status=[status])
