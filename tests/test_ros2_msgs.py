from dataclasses import dataclass

import pytest
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

from fingerdrive.ros2 import msgs

# The hashes ROS 2 (Jazzy and later) publishes for these types, from rosidl_generator_type_description.
PUBLISHED = {
    msgs.Time: "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    msgs.Header: "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    msgs.Point: "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
    msgs.Twist: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    msgs.Odometry: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    msgs.Path: "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
    msgs.LaserScan: "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
}


@pytest.mark.parametrize("cls", list(PUBLISHED), ids=lambda c: c.__name__)
def test_type_hashes_equal_the_published_ones(cls):
    assert msgs.type_hash(cls) == PUBLISHED[cls]


def test_a_wrong_member_order_or_width_changes_the_hash():
    @dataclass
    class Swapped(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        nanosec: t.uint32 = 0
        sec: t.int32 = 0

    @dataclass
    class Narrow(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: t.int16 = 0
        nanosec: t.uint32 = 0

    assert msgs.type_hash(Swapped) != PUBLISHED[msgs.Time]
    assert msgs.type_hash(Narrow) != PUBLISHED[msgs.Time]


def test_type_names_follow_ros2_dds_naming():
    assert msgs.Twist.__idl_typename__ == "geometry_msgs::msg::dds_::Twist_"
    assert msgs.ros_type_name(msgs.Odometry) == "nav_msgs/msg/Odometry"
    described = msgs.type_description(msgs.Odometry)
    names = [d["type_name"] for d in described["referenced_type_descriptions"]]
    assert names == sorted(names) and "geometry_msgs/msg/TwistWithCovariance" in names


def test_messages_round_trip_through_xcdr1():
    odom = msgs.Odometry(child_frame_id="base_link")
    odom.pose.pose.position.x = 1.25
    odom.pose.covariance[35] = 0.5
    data = odom.serialize()
    assert data[:2] == b"\x00\x01"  # CDR little-endian encapsulation, what rmw_cyclonedds sends
    assert msgs.Odometry.deserialize(data) == odom
    scan = msgs.LaserScan(angle_increment=0.01, ranges=[1.0, float("inf"), 2.5])
    back = msgs.LaserScan.deserialize(scan.serialize())
    assert back.ranges[0] == 1.0 and back.ranges[1] == float("inf") and back.ranges[2] == 2.5
