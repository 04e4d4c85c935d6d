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

from ..errors import ParameterError

__all__ = [
    "COMMAND_QOS",
    "ROUTE_QOS",
    "SENSOR_QOS",
    "Node",
    "domain_id",
    "loopback_config",
    "ros_topic",
]

# ROS 2's default: reliable, keep-last 10, volatile. A best-effort reader matches reliable and
# best-effort writers alike, which is why sensor topics are read best-effort (rclcpp's SensorDataQoS).
COMMAND_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(10))
SENSOR_QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
# A route source must stay alive: its writer asserts liveliness with this lease, and a follower that
# sees it lapse stops the robot (the route came from someone who is no longer there).
ROUTE_LEASE_S = 0.3
ROUTE_QOS = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.History.KeepLast(1),
    Policy.Liveliness.Automatic(duration(seconds=ROUTE_LEASE_S)),
)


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
