"""ROS 2 messages as Cyclone DDS types, so fingerdrive talks to ROS 2 nodes without ROS installed.

Each class is the DDS form of a ROS 2 message: the type name ``pkg::msg::dds_::Name_``, the members in
the order and with the types of the ``.msg`` definition (final, keyless structs, XCDR1, which is what
``rmw_cyclonedds_cpp`` puts on the wire). :func:`type_hash` computes the REP 2011 hash (``RIHS01_…``)
from these very classes, so a test can compare them with the hashes ROS 2 publishes: a missing field,
a wrong order or a wrong width changes the hash.

(No ``from __future__ import annotations`` here: Cyclone resolves member annotations at run time and
cannot resolve the string ``"str"``.)
"""

import hashlib
import json
import typing
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, cast

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

__all__ = [
    "Header",
    "LaserScan",
    "Odometry",
    "Path",
    "Point",
    "Pose",
    "PoseStamped",
    "PoseWithCovariance",
    "Quaternion",
    "Time",
    "Twist",
    "TwistWithCovariance",
    "Vector3",
    "ros_type_name",
    "type_hash",
]


# Cyclone reads the member types at run time (IDL arrays and sequences); type checkers see lists.
if TYPE_CHECKING:
    Covariance = list[float]
    Float32Sequence = list[float]
else:
    Covariance = t.array[t.float64, 36]
    Float32Sequence = t.sequence[t.float32]


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: Covariance = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: Covariance = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


if TYPE_CHECKING:
    PoseStampedSequence = list[PoseStamped]
else:
    PoseStampedSequence = t.sequence[PoseStamped]


@dataclass
class Path(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
    header: Header = field(default_factory=Header)
    poses: PoseStampedSequence = field(default_factory=list)


@dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header = field(default_factory=Header)
    angle_min: t.float32 = 0.0
    angle_max: t.float32 = 0.0
    angle_increment: t.float32 = 0.0
    time_increment: t.float32 = 0.0
    scan_time: t.float32 = 0.0
    range_min: t.float32 = 0.0
    range_max: t.float32 = 0.0
    ranges: Float32Sequence = field(default_factory=list)
    intensities: Float32Sequence = field(default_factory=list)


def ros_type_name(cls: type[IdlStruct]) -> str:
    """``geometry_msgs::msg::dds_::Twist_`` → ``geometry_msgs/msg/Twist``."""
    pkg, kind, _, name = cls.__idl_typename__.split("::")
    return f"{pkg}/{kind}/{name.rstrip('_')}"


# type_description_interfaces/msg/FieldType.msg; sequences add 144, fixed arrays 48.
_FIELD_TYPE_ID = {
    "nested": 1,
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "bool": 15,
    "byte": 16,
    "string": 17,
}
_ARRAY_OFFSET = 48
_SEQUENCE_OFFSET = 144


def _scalar(tp: Any) -> tuple[str, str]:
    """(kind, nested ROS type name or "") of a member type without array or sequence."""
    if isinstance(tp, type) and issubclass(tp, IdlStruct):
        return "nested", ros_type_name(tp)
    if tp is str:
        return "string", ""
    if tp is bool:
        return "bool", ""
    if typing.get_origin(tp) is typing.Annotated:
        tag = typing.get_args(tp)[1]
        if isinstance(tag, str):
            return tag, ""
    raise TypeError(f"no ROS 2 field type for {tp!r}")


def _field_type(tp: Any) -> dict[str, Any]:
    capacity, offset = 0, 0
    if typing.get_origin(tp) is typing.Annotated:
        holder = typing.get_args(tp)[1]
        if isinstance(holder, t.array):
            tp, capacity, offset = holder.subtype, holder.length, _ARRAY_OFFSET
        elif isinstance(holder, t.sequence):
            if holder.max_length is not None:
                raise TypeError("bounded sequences are not used by these messages")
            tp, offset = holder.subtype, _SEQUENCE_OFFSET
    kind, nested = _scalar(tp)
    return {
        "type_id": _FIELD_TYPE_ID[kind] + offset,
        "capacity": capacity,
        "string_capacity": 0,
        "nested_type_name": nested,
    }


def _individual(cls: type[IdlStruct]) -> tuple[dict[str, Any], list[type[IdlStruct]]]:
    hints = typing.get_type_hints(cls, include_extras=True)
    described, nested = [], []
    for f in fields(cast(Any, cls)):
        tp = hints[f.name]
        described.append({"name": f.name, "type": _field_type(tp)})
        inner = tp
        if typing.get_origin(tp) is typing.Annotated and isinstance(
            typing.get_args(tp)[1], (t.array, t.sequence)
        ):
            inner = typing.get_args(tp)[1].subtype
        if isinstance(inner, type) and issubclass(inner, IdlStruct):
            nested.append(inner)
    return {"type_name": ros_type_name(cls), "fields": described}, nested


def type_description(cls: type[IdlStruct]) -> dict[str, Any]:
    """The ``TypeDescription`` of REP 2011 (without default values, as hashed): the type and every
    type it references, the latter sorted by name."""
    top, pending = _individual(cls)
    referenced: dict[str, dict[str, Any]] = {}
    while pending:
        nested = pending.pop()
        name = ros_type_name(nested)
        if name not in referenced:
            referenced[name], more = _individual(nested)
            pending.extend(more)
    return {
        "type_description": top,
        "referenced_type_descriptions": [referenced[k] for k in sorted(referenced)],
    }


def type_hash(cls: type[IdlStruct]) -> str:
    """The REP 2011 type hash ``RIHS01_<sha256>`` of a message class."""
    # The separators are those of rosidl_generator_type_description (libyaml's, fixed).
    text = json.dumps(type_description(cls), ensure_ascii=True, allow_nan=False, separators=(", ", ": "))
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()
