#!/usr/bin/env python3
"""Writes the ROS bag fixtures of crates/prism-cli/tests/fixtures/ from the committed Intel excerpt,
with third-party writers, so that the tests read bags that this project did not write:

  intel-excerpt.bag                ROS 1 bag, lz4 chunks (rosbags.rosbag1)
  intel-excerpt-bz2.bag            ROS 1 bag of the first 50 scans, bz2 chunks (rosbags.rosbag1)
  intel-excerpt-ros2/              ROS 2 bag folder, MCAP storage (rosbags.rosbag2)
  intel-excerpt-mcap-py.mcap       ROS 2 MCAP, zstd chunks (mcap + mcap-ros2-support)

Each holds the first SCANS scans of the excerpt: /scan (sensor_msgs/LaserScan, frame laser),
/odom (nav_msgs/Odometry odom -> base_link, the log's pose), the same on /tf, base_link -> laser
on /tf_static, /ground_truth (nav_msgs/Odometry map -> base_link, the log's pose) and, at every
fifth scan, /points (sensor_msgs/PointCloud2 of the scan's returns, frame laser).

    pip install rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0 zstandard lz4
    python3 scripts/make_bag_fixtures.py
"""
import gzip
import math
import shutil
import struct
import sys
from pathlib import Path

from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import Writer as Ros2Writer, StoragePlugin
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "crates/prism-cli/tests/fixtures"
LOG = FIXTURES / "intel-excerpt-corrected.log.gz"
SCANS = 300
LASER_MAX = 50.0
CLOUD_EVERY = 5


def read_scans():
    """(stamp, ranges, angle_min, angle_increment, (x, y, theta)) of each FLASER line."""
    scans = []
    laser_max = 80.0
    with gzip.open(LOG, "rt") as log:
        for line in log:
            tokens = line.split()
            if tokens[:1] == ["PARAM"] and tokens[1] == "robot_front_laser_max":
                laser_max = float(tokens[2])
            if tokens[:1] != ["FLASER"]:
                continue
            n = int(tokens[1])
            ranges = [float(v) for v in tokens[2 : 2 + n]]
            x, y, theta = (float(v) for v in tokens[2 + n : 5 + n])
            stamp = float(tokens[8 + n])
            increment = math.pi / (n - 1) if n % 2 == 1 else math.pi / n
            scans.append((stamp, ranges, -math.pi / 2, increment, (x, y, theta)))
            if len(scans) == SCANS:
                break
    return scans, laser_max


def quaternion(theta):
    return (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))


def cloud_points(ranges, angle_min, increment, laser_max):
    points = []
    for i, r in enumerate(ranges):
        if 0 < r < laser_max:
            a = angle_min + i * increment
            points.append((r * math.cos(a), r * math.sin(a), 0.0))
    return points


def typed_messages(ts, ros1, scans, laser_max):
    """(topic, msgtype, stamp_ns, message) in time order, as rosbags message objects."""
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]

    def header(stamp_ns, frame):
        time = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        if ros1:
            return T["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=time, frame_id=frame)

    def transform(stamp_ns, parent, child, x, y, theta):
        qx, qy, qz, qw = quaternion(theta)
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(stamp_ns, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            ),
        )

    def odometry(stamp_ns, parent, x, y, theta):
        import numpy as np

        qx, qy, qz, qw = quaternion(theta)
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        return T["nav_msgs/msg/Odometry"](
            header=header(stamp_ns, parent),
            child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                covariance=np.zeros(36),
            ),
        )

    import numpy as np

    tf_type = "tf2_msgs/msg/TFMessage"
    first_ns = round(scans[0][0] * 1e9)
    yield "/tf_static", tf_type, first_ns, T[tf_type](
        transforms=[transform(first_ns, "base_link", "laser", 0.0, 0.0, 0.0)]
    )
    for index, (stamp, ranges, angle_min, increment, (x, y, theta)) in enumerate(scans):
        ns = round(stamp * 1e9)
        yield "/scan", "sensor_msgs/msg/LaserScan", ns, T["sensor_msgs/msg/LaserScan"](
            header=header(ns, "laser"),
            angle_min=angle_min,
            angle_max=angle_min + (len(ranges) - 1) * increment,
            angle_increment=increment,
            time_increment=0.0,
            scan_time=0.0,
            range_min=0.0,
            range_max=laser_max,
            ranges=np.array(ranges, dtype=np.float32),
            intensities=np.array([], dtype=np.float32),
        )
        yield "/odom", "nav_msgs/msg/Odometry", ns, odometry(ns, "odom", x, y, theta)
        yield "/tf", tf_type, ns, T[tf_type](transforms=[transform(ns, "odom", "base_link", x, y, theta)])
        yield "/ground_truth", "nav_msgs/msg/Odometry", ns, odometry(ns, "map", x, y, theta)
        if index % CLOUD_EVERY == 0:
            points = cloud_points(ranges, angle_min, increment, laser_max)
            data = np.frombuffer(b"".join(struct.pack("<fff", *p) for p in points), dtype=np.uint8)
            Field = T["sensor_msgs/msg/PointField"]
            fields = [Field(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
            yield "/points", "sensor_msgs/msg/PointCloud2", ns, T["sensor_msgs/msg/PointCloud2"](
                header=header(ns, "laser"),
                height=1,
                width=len(points),
                fields=fields,
                is_bigendian=False,
                point_step=12,
                row_step=12 * len(points),
                data=data,
                is_dense=True,
            )


def write_ros1(scans, laser_max, name="intel-excerpt.bag", compression="LZ4"):
    path = FIXTURES / name
    path.unlink(missing_ok=True)
    ts = get_typestore(Stores.ROS1_NOETIC)
    # The Noetic store lacks tf2_msgs; its one message is registered from its definition.
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    writer = Ros1Writer(path)
    writer.set_compression(getattr(Ros1Writer.CompressionFormat, compression))
    connections = {}
    with writer:
        for topic, msgtype, ns, message in typed_messages(ts, True, scans, laser_max):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(connections[topic], ns, ts.serialize_ros1(message, msgtype))
    return path


def write_ros2(scans, laser_max):
    path = FIXTURES / "intel-excerpt-ros2"
    shutil.rmtree(path, ignore_errors=True)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    connections = {}
    with Ros2Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, msgtype, ns, message in typed_messages(ts, False, scans, laser_max):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(connections[topic], ns, ts.serialize_cdr(message, msgtype))
    return path


def write_mcap_py(scans, laser_max):
    """The same messages through the mcap library's ROS 2 writer (zstd chunks)."""
    from mcap_ros2.writer import Writer as McapRos2Writer

    path = FIXTURES / "intel-excerpt-mcap-py.mcap"
    ts = get_typestore(Stores.ROS2_HUMBLE)
    schemas = {}
    with open(path, "wb") as stream:
        writer = McapRos2Writer(stream)
        for topic, msgtype, ns, message in typed_messages(ts, False, scans, laser_max):
            name = msgtype.replace("/msg/", "/")
            if msgtype not in schemas:
                schemas[msgtype] = writer.register_msgdef(msgtype, ros2_msgdef(msgtype))
            writer.write_message(topic, schemas[msgtype], to_dict(message), log_time=ns, publish_time=ns)
        writer.finish()
    return path


ROS2_DEFINITIONS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
    "sensor_msgs/PointField": "string name\nuint32 offset\nuint8 datatype\nuint32 count",
    "sensor_msgs/LaserScan": "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities",
    "sensor_msgs/PointCloud2": "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense",
    "nav_msgs/Odometry": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
}


def ros2_msgdef(msgtype):
    """The ROS 2 definition of `msgtype` with its dependencies, in the layout ros2 bag stores."""
    name = msgtype.replace("/msg/", "/")
    seen, order, stack = set(), [], [name]
    while stack:
        current = stack.pop(0)
        if current in seen:
            continue
        seen.add(current)
        order.append(current)
        for line in ROS2_DEFINITIONS[current].splitlines():
            field_type = line.split()[0].split("[")[0]
            if "/" in field_type:
                stack.append(field_type)
    text = ROS2_DEFINITIONS[name] + "\n"
    for dependency in order[1:]:
        text += "=" * 80 + "\nMSG: " + dependency + "\n" + ROS2_DEFINITIONS[dependency] + "\n"
    return text


def to_dict(message):
    """A rosbags message as the plain dicts and lists that mcap_ros2 encodes."""
    import numpy as np

    if isinstance(message, np.ndarray):
        return message.tolist() if message.dtype != np.uint8 else message.tobytes()
    if isinstance(message, list):
        return [to_dict(m) for m in message]
    if hasattr(message, "__dataclass_fields__"):
        return {
            name: to_dict(getattr(message, name))
            for name in message.__dataclass_fields__
            if name != "__msgtype__"
        }
    return message


def main():
    scans, laser_max = read_scans()
    written = (
        write_ros1(scans, laser_max),
        write_ros1(scans[:50], laser_max, "intel-excerpt-bz2.bag", "BZ2"),
        write_ros2(scans, laser_max),
        write_mcap_py(scans, laser_max),
    )
    for path in written:
        size = sum(f.stat().st_size for f in ([path] if path.is_file() else path.iterdir()))
        print(f"{path.relative_to(ROOT)}: {size / 1024:.0f} kB", file=sys.stderr)


if __name__ == "__main__":
    main()
