"""rosbags, imported on first use, and the few message helpers the exporters share.

rosbags (pure Python, Apache-2.0) writes ROS 2 bags without a ROS installation; it is the optional extra ``ros``
(``pip install 'uvms[ros]'``), so this module imports it only when a bag is written and says which extra to
install when it is missing. The message definitions are those of ROS 2 Humble, which Jazzy's equal for every
type written here (the same RIHS01 hashes), so one bag serves both.
"""

from __future__ import annotations

from functools import cache
from types import SimpleNamespace

import numpy as np

from uvms.errors import ConfigError

EXTRA = "ros"


@cache
def rosbags() -> SimpleNamespace:
    """The parts of rosbags in use: ``Writer``, ``StoragePlugin``, ``CompressionMode``, ``CompressionFormat``,
    the typestore ``ts``, its classes ``T`` (``T.String``, ``T.Header``, ...) and ``LATCHED`` (the QoS offer
    of a transient-local topic)."""
    try:
        from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ConfigError("--ros2-bag", "writing a ROS 2 bag needs the package rosbags, which is not installed",
                          f"pip install 'uvms[{EXTRA}]'") from None
    ts = get_typestore(Stores.ROS2_HUMBLE)
    names = {
        "String": "std_msgs/msg/String", "Header": "std_msgs/msg/Header", "Float64": "std_msgs/msg/Float64",
        "Bool": "std_msgs/msg/Bool", "Int32": "std_msgs/msg/Int32", "ColorRGBA": "std_msgs/msg/ColorRGBA",
        "Float64MultiArray": "std_msgs/msg/Float64MultiArray", "MultiArrayLayout": "std_msgs/msg/MultiArrayLayout",
        "MultiArrayDimension": "std_msgs/msg/MultiArrayDimension", "Time": "builtin_interfaces/msg/Time",
        "Duration": "builtin_interfaces/msg/Duration", "Clock": "rosgraph_msgs/msg/Clock",
        "TFMessage": "tf2_msgs/msg/TFMessage", "TransformStamped": "geometry_msgs/msg/TransformStamped",
        "Transform": "geometry_msgs/msg/Transform", "Vector3": "geometry_msgs/msg/Vector3",
        "Quaternion": "geometry_msgs/msg/Quaternion", "Point": "geometry_msgs/msg/Point",
        "Pose": "geometry_msgs/msg/Pose", "PoseStamped": "geometry_msgs/msg/PoseStamped",
        "Wrench": "geometry_msgs/msg/Wrench", "WrenchStamped": "geometry_msgs/msg/WrenchStamped",
        "JointState": "sensor_msgs/msg/JointState", "CameraInfo": "sensor_msgs/msg/CameraInfo",
        "CompressedImage": "sensor_msgs/msg/CompressedImage", "RegionOfInterest": "sensor_msgs/msg/RegionOfInterest",
        "Path": "nav_msgs/msg/Path", "Marker": "visualization_msgs/msg/Marker",
        "MarkerArray": "visualization_msgs/msg/MarkerArray", "ImageMarker": "visualization_msgs/msg/ImageMarker",
        "UVCoordinate": "visualization_msgs/msg/UVCoordinate", "MeshFile": "visualization_msgs/msg/MeshFile",
    }
    infinite = QosTime(2147483647, 4294967295)
    # what a latched publisher offers (robot_state_publisher's /robot_description and /tf_static): a late
    # subscriber with transient-local durability (RViz's RobotModel, tf2's static listener) still gets the message
    latched = [Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, infinite, infinite,
                   QosLiveliness.AUTOMATIC, infinite, False)]
    return SimpleNamespace(Writer=Writer, StoragePlugin=StoragePlugin, CompressionMode=CompressionMode,
                           CompressionFormat=CompressionFormat, ts=ts,
                           T=SimpleNamespace(**{k: ts.types[v] for k, v in names.items()}), LATCHED=latched)


def stamp(T, ns: int):
    """builtin_interfaces/Time of a time in nanoseconds."""
    return T.Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def header(T, ns: int, frame_id: str):
    return T.Header(stamp=stamp(T, ns), frame_id=frame_id)


def probe_header(T, v, frame_id: str):
    """A header whose stamp is the columns ``sec`` and ``nanosec`` of a :class:`~uvms.export.cdr.FixedLayout`."""
    return T.Header(stamp=T.Time(sec=v.i4("sec"), nanosec=v.u4("nanosec")), frame_id=frame_id)


def vector3(T, xyz):
    x, y, z = (float(a) for a in xyz)
    return T.Vector3(x=x, y=y, z=z)


def point(T, xyz):
    x, y, z = (float(a) for a in xyz)
    return T.Point(x=x, y=y, z=z)


def quaternion(T, xyzw):
    x, y, z, w = (float(a) for a in xyzw)
    return T.Quaternion(x=x, y=y, z=z, w=w)


def pose(T, p, xyzw):
    return T.Pose(position=point(T, p), orientation=quaternion(T, xyzw))


def color(T, rgba):
    r, g, b, a = (float(c) for c in rgba)
    return T.ColorRGBA(r=r, g=g, b=b, a=a)


def multi_array(T, data, dims: list[tuple[str, int]]):
    """std_msgs/Float64MultiArray of ``data`` with a row-major layout of ``dims`` [(label, size), ...]."""
    strides = np.cumprod([size for _, size in dims][::-1])[::-1]
    layout = T.MultiArrayLayout(dim=[T.MultiArrayDimension(label=label, size=int(size), stride=int(stride))
                                     for (label, size), stride in zip(dims, strides)], data_offset=0)
    return T.Float64MultiArray(layout=layout, data=np.asarray(data, dtype=np.float64))
