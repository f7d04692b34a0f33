"""The swarm's ROS 2 topics: names, standard message types and what each carries.

Pure data (no rclpy import), shared by the nodes, the recorder, ``swarm analyze`` and
``swarm replay``. All frames are ``world``; all stamps are simulated time
``t = step * dt`` (``builtin_interfaces/Time``), so log times in a bag come from stamps.

Recorded (the bag of a run, what ``swarm analyze`` reads)
---------------------------------------------------------
``/clock``            rosgraph_msgs/msg/Clock          simulated time, every recorded step
``/swarm/states``     sensor_msgs/msg/PointCloud2      whole-swarm state every ``record_every``
                                                       steps: one point per agent, fields
                                                       x, y, z (=0), vx, vy (float64) and id
                                                       (uint32); Foxglove draws it as points
``/swarm/com``        nav_msgs/msg/Odometry            centre of mass R (pose.position) and
                                                       its velocity R' (twist.linear) every
                                                       step; ``pose.covariance[0]`` carries
                                                       the fraction of pairs delivered delayed
``/swarm/poincare``   geometry_msgs/msg/PointStamped   one message per crossing of the
                                                       drift-immune CoM velocity section
``/swarm/poses``      geometry_msgs/msg/PoseArray      agent poses (heading = velocity
                                                       direction) for Foxglove, every
                                                       ``record_every`` steps
``/swarm/status``     diagnostic_msgs/msg/DiagnosticArray  live classification (state,
                                                       dynamics, metrics as key/values)
``/swarm/network``    geometry_msgs/msg/Vector3Stamped  under a network model (stochastic,
                                                       multihop, loss, jitter) only, every
                                                       step: what the network did, x = delayed
                                                       fraction, y = mean delay (time units),
                                                       z = loss rate (lost per pair)

Internal (the lockstep protocol between the nodes, ``std_msgs/msg/UInt8MultiArray`` with
the binary header of :mod:`swarm_ros.protocol`; never recorded)
-------------------------------------------------------------------------------------
``/swarm/net/up``         agents -> network: each group's stage state
``/swarm/net/tables``     network -> agents: the sender tables r(t), r(t - tau)
``/swarm/net/down/g<k>``  network -> group k: which version of each sender is delivered
``/swarm/net/state``      network -> monitor: the whole swarm every step
``/swarm/net/ack``        monitor -> network: flow-control acknowledgements

Metadata records in the bag: ``swarm_params`` (the SwarmParams as strings) and
``swarm_run`` (layout, record_every, software version).
"""
from __future__ import annotations

FRAME_ID = "world"

UP_TOPIC = "/swarm/net/up"
TABLES_TOPIC = "/swarm/net/tables"
STATE_TOPIC = "/swarm/net/state"
ACK_TOPIC = "/swarm/net/ack"


def down_topic(group: int) -> str:
    """The network's delivery topic of agent group ``group``."""
    return f"/swarm/net/down/g{group}"


CLOCK = ("/clock", "rosgraph_msgs/msg/Clock")
STATES = ("/swarm/states", "sensor_msgs/msg/PointCloud2")
COM = ("/swarm/com", "nav_msgs/msg/Odometry")
POINCARE = ("/swarm/poincare", "geometry_msgs/msg/PointStamped")
POSES = ("/swarm/poses", "geometry_msgs/msg/PoseArray")
STATUS = ("/swarm/status", "diagnostic_msgs/msg/DiagnosticArray")

NETWORK = ("/swarm/network", "geometry_msgs/msg/Vector3Stamped")

RECORDED = (CLOCK, STATES, COM, POINCARE, POSES, STATUS)
#: recorded in addition to RECORDED when the run has a network model (``positions_path``)
RECORDED_WITH_NETWORK = (NETWORK,)

#: field layout of /swarm/states points: (name, offset bytes, PointField datatype, count)
STATE_FIELDS = (("x", 0, 8, 1), ("y", 8, 8, 1), ("z", 16, 8, 1),
                ("vx", 24, 8, 1), ("vy", 32, 8, 1), ("id", 40, 6, 1))
STATE_POINT_STEP = 48  # 44 bytes of fields, padded so doubles stay 8-aligned

METADATA_PARAMS = "swarm_params"
METADATA_RUN = "swarm_run"
