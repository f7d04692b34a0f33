"""Bags open in a real third-party rosbag2 reader: ``rosbags`` (pure Python, its own CDR
decoder and its own copy of the Jazzy message definitions) opens the single file and the
bag directory, and every message decodes to the values of the run that was recorded.
The ``rosbag2`` metadata record is checked against the metadata that ``rosbags``' own
rosbag2 writer produces."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from bagutil import offline_crossings, record_small

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
SAVE_EVERY = 5
T_END = 40.0


@pytest.fixture(scope="module", params=["file", "directory"])
def recorded(request, tmp_path_factory):
    base = tmp_path_factory.mktemp("rosbags")
    target = base / "run.mcap" if request.param == "file" else f"{base / 'run'}/"
    params, result, summary = record_small(Path(target) if request.param == "file" else target,
                                           save_every=SAVE_EVERY, t_end=T_END)
    return Path(target), params, result, summary


def _index(t_array, t):
    i = int(np.argmin(np.abs(t_array - t)))
    assert abs(t_array[i] - t) < 1e-9, t
    return i


def _cloud_xyv(msg) -> np.ndarray:
    """(N, 4) x, y, vx, vy of a PointCloud2 decoded by rosbags, read by its PointFields."""
    dtypes = {7: "<f4", 8: "<f8", 6: "<u4"}
    fields = {f.name: (f.offset, dtypes[f.datatype]) for f in msg.fields}
    raw = np.asarray(msg.data, dtype=np.uint8).reshape(msg.width * msg.height, msg.point_step)
    cols = []
    for name in ("x", "y", "vx", "vy"):
        off, dt = fields[name]
        size = np.dtype(dt).itemsize
        cols.append(raw[:, off:off + size].copy().view(dt)[:, 0])
    return np.stack(cols, axis=1)


def test_rosbags_decodes_every_message_to_the_recorded_values(recorded):
    path, params, result, summary = recorded
    n = params.n_agents
    counts: dict[str, int] = {}
    crossings = []
    with Reader(path) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            "/clock": "rosgraph_msgs/msg/Clock", "/swarm/states": "sensor_msgs/msg/PointCloud2",
            "/swarm/com": "nav_msgs/msg/Odometry", "/swarm/poincare": "geometry_msgs/msg/PointStamped",
            "/swarm/poses": "geometry_msgs/msg/PoseArray",
            "/swarm/status": "diagnostic_msgs/msg/DiagnosticArray"}
        for conn, stamp, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            t = stamp / 1e9
            if conn.topic != "/swarm/status":
                header_stamp = msg.clock if conn.topic == "/clock" else msg.header.stamp
                assert header_stamp.sec * 1_000_000_000 + header_stamp.nanosec == stamp
            if conn.topic == "/swarm/com":
                i = _index(result.com_t, t)
                assert msg.header.frame_id == "world"
                assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == tuple(result.com[i])
                assert (msg.twist.twist.linear.x, msg.twist.twist.linear.y) == \
                    tuple(result.com_velocity[i])
                assert msg.pose.covariance[0] == result.delayed_fraction[i]
            elif conn.topic == "/swarm/states":
                i = _index(result.t, t)
                got = _cloud_xyv(msg)
                assert got.shape == (n, 4)
                assert np.array_equal(got[:, :2], result.positions[i])
                assert np.array_equal(got[:, 2:], result.velocities[i])
            elif conn.topic == "/swarm/poses":
                i = _index(result.t, t)
                xy = np.array([[p.position.x, p.position.y] for p in msg.poses])
                assert np.array_equal(xy, result.positions[i])
            elif conn.topic == "/swarm/poincare":
                crossings.append((t, msg.point.x, msg.point.y))
            elif conn.topic == "/swarm/status":
                values = {kv.key: json.loads(kv.value) for s in msg.status for kv in s.values}
                assert values["state"] == summary["state"]
                assert values["dynamics"] == summary["dynamics"]
        assert reader.message_count == sum(counts.values())
    assert counts["/swarm/com"] == counts["/clock"] == len(result.com_t)
    assert counts["/swarm/states"] == len(result.t)
    times, vals = offline_crossings(result.com_t, result.com_velocity)
    assert len(crossings) == len(times) >= 1
    got = np.array(crossings)
    assert np.allclose(got[:, 0], times, atol=1e-9) and np.allclose(got[:, 1:], vals, atol=1e-9)


def _rosbag2_record(mcap_path: Path) -> dict:
    from mcap.reader import make_reader
    with open(mcap_path, "rb") as fh:
        recs = [m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2"]
    assert len(recs) == 1 and set(recs[0].metadata) == {"serialized_metadata"}
    return yaml.safe_load(recs[0].metadata["serialized_metadata"])


def _reference_metadata(tmp_path: Path) -> dict:
    """What rosbags' own rosbag2 writer (version 9, MCAP) writes into metadata.yaml."""
    from rosbags.rosbag2 import StoragePlugin
    ref = tmp_path / "reference"
    with Writer(ref, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=TYPESTORE)
        clock = TYPESTORE.types["rosgraph_msgs/msg/Clock"]
        stamp = TYPESTORE.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0)
        w.write(conn, 10**9, TYPESTORE.serialize_cdr(clock(clock=stamp), clock.__msgtype__))
    return yaml.safe_load((ref / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_rosbag2_record_and_metadata_yaml_as_rosbag2_writes_them(recorded, tmp_path):
    path, params, result, _ = recorded
    mcap_path = path if path.is_file() else next(path.glob("*.mcap"))
    info = _rosbag2_record(mcap_path)
    ref = _reference_metadata(tmp_path)
    assert set(info) == set(ref)
    topic_ref = ref["topics_with_message_count"][0]
    for entry in info["topics_with_message_count"]:
        assert set(entry) == set(topic_ref)
        assert set(entry["topic_metadata"]) == set(topic_ref["topic_metadata"])
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert set(info["files"][0]) == set(ref["files"][0])
    assert (info["version"], info["storage_identifier"]) == (9, "mcap")
    assert info["relative_file_paths"] == [mcap_path.name] == [info["files"][0]["path"]]
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == round(T_END * 1e9)
    with Reader(path) as reader:  # rosbags' counts from the file itself
        by_topic = {c.topic: c.msgcount for c in reader.connections}
        assert info["message_count"] == reader.message_count
    assert {e["topic_metadata"]["name"]: e["message_count"]
            for e in info["topics_with_message_count"]} == by_topic
    if path.is_dir():  # the directory form: metadata.yaml holds the same mapping
        assert mcap_path.name == "run_0.mcap"
        assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run_0.mcap"]
        on_disk = yaml.safe_load((path / "metadata.yaml").read_text())
        assert on_disk == {"rosbag2_bagfile_information": info}


def test_project_commands_read_the_directory_form(recorded, swarm_cmd):
    import subprocess
    path, params, result, _ = recorded
    if path.is_file():
        pytest.skip("the directory form only")
    proc = subprocess.run([*swarm_cmd, "analyze", str(path), "--json", "-q"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["format"] == "mcap"
    proc = subprocess.run([*swarm_cmd, "info", str(path), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    with Reader(path) as reader:
        assert json.loads(proc.stdout)["messages"] == reader.message_count
