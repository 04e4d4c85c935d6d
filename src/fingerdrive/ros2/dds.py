"""Cyclone DDS set up the way ROS 2 uses it: domain, participant, QoS and topic names.

The participant is configured before it exists. With ``CYCLONEDDS_URI`` set (the usual way to point
Cyclone at a robot network), that configuration is used as it is; otherwise fingerdrive stays on
loopback, unicast to 127.0.0.1 only: this machine's loopback has no multicast, and an unconfigured
participant would pick the first Ethernet interface and multicast on it. The domain is
``ROS_DOMAIN_ID`` (default 0), as for ROS 2 nodes.
"""

import os
from dataclasses import dataclass
from typing import Any

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from fingerdrive.errors import ParameterError

__all__ = [
    "COMMAND_QOS",
    "ROS_DEFAULT_QOS",
    "ROUTE_QOS",
    "SENSOR_QOS",
    "Node",
    "domain_id",
    "loopback_config",
    "ros_topic",
]

# ROS 2's default (rmw_qos_profile_default): reliable, keep-last 10, volatile, automatic liveliness with
# an infinite lease, no deadline. DDS matches a reader only with writers that offer at least what it
# requests, so a reader must request no more than this to hear ordinary ROS 2 publishers (a finite
# liveliness lease, for one, refuses every one of them: LIVELINESS). A best-effort reader matches
# reliable and best-effort writers alike, which is why sensor topics are read best-effort (rclcpp's
# SensorDataQoS).
ROS_DEFAULT_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.History.KeepLast(10),
    Policy.Durability.Volatile,
    Policy.Liveliness.Automatic(duration(infinite=True)),
)
COMMAND_QOS = ROS_DEFAULT_QOS
SENSOR_QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
# Routes are read (``follow``) and written (``serve``) with ROS 2's default, so that ``ros2 topic pub``
# and planner nodes are heard. Whether the route's source is still there is told by DDS discovery (the
# publisher unmatched: at once when it leaves in order, after the participant's lease, 10 s by
# default, when it dies), not by a liveliness lease.
ROUTE_QOS = ROS_DEFAULT_QOS


def domain_id() -> int:
    text = os.environ.get("ROS_DOMAIN_ID", "0")
    try:
        value = int(text)
    except ValueError:
        raise ParameterError(f"ROS_DOMAIN_ID must be an integer, got {text!r}") from None
    if not 0 <= value <= 232:
        raise ParameterError(f"ROS_DOMAIN_ID must be in 0..232, got {value}")
    return value


def loopback_config(max_participants: int = 30) -> str:
    """Cyclone configuration for loopback only: interface ``lo``, no multicast, peer 127.0.0.1, and
    participant indices for up to ``max_participants`` processes on this machine."""
    return (
        "<CycloneDDS><Domain id='any'><General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
        "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{max_participants}</MaxAutoParticipantIndex>"
        "<Peers><Peer address='127.0.0.1'/></Peers></Discovery></Domain></CycloneDDS>"
    )


def ros_topic(namespace: str, name: str) -> str:
    """The DDS topic of ROS topic ``/<namespace>/<name>``: ``rt/<namespace>/<name>``."""
    ns = namespace.strip("/")
    if not ns or any(not part.replace("_", "").isalnum() or part[0].isdigit() for part in ns.split("/")):
        raise ParameterError(
            f"namespace {namespace!r} is not a ROS name (letters, digits and _, not starting with a digit)"
        )
    return f"rt/{ns}/{name}"


@dataclass(eq=False)
class Node:
    """One DDS participant with ROS-named topics: what a ROS 2 node would own."""

    participant: DomainParticipant
    _domain: Domain | None

    @classmethod
    def create(cls) -> "Node":
        did = domain_id()
        domain = None if os.environ.get("CYCLONEDDS_URI") else Domain(did, loopback_config())
        return cls(DomainParticipant(did), domain)

    def _topic(self, namespace: str, name: str, message_type: type[Any]) -> Topic[Any]:
        return Topic(self.participant, ros_topic(namespace, name), message_type)

    def writer(
        self, namespace: str, name: str, message_type: type[Any], qos: Qos = COMMAND_QOS
    ) -> DataWriter[Any]:
        return DataWriter(self.participant, self._topic(namespace, name, message_type), qos=qos)

    def reader(
        self, namespace: str, name: str, message_type: type[Any], qos: Qos = SENSOR_QOS
    ) -> DataReader[Any]:
        return DataReader(self.participant, self._topic(namespace, name, message_type), qos=qos)
