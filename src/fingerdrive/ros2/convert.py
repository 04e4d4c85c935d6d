"""Pure conversions between ROS 2 messages and fingerdrive's arrays (REP 103: x forward, y left,
heading counter-clockwise from +x; REP 105: ``map`` → ``odom`` → ``base_link``).

Nothing here touches the network: every function is tested on its own.
"""

import math
from dataclasses import dataclass

import numpy as np

from fingerdrive._check import FloatArray
from fingerdrive.errors import FormatError
from fingerdrive.planning.bezier import derivative, evaluate, sample_parameters
from fingerdrive.ros2.msgs import (
    Header,
    LaserScan,
    Odometry,
    Path,
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    Quaternion,
    Time,
    Twist,
    TwistWithCovariance,
    Vector3,
)

__all__ = [
    "OdomSample",
    "compose",
    "extrapolate",
    "odom_sample",
    "odometry",
    "path_from_poses",
    "path_from_segments",
    "poses_from_path",
    "quaternion",
    "scan_obstacles",
    "scan_points",
    "seconds",
    "stamp",
    "twist",
    "wheel_speeds",
    "yaw",
]

_NS = 1_000_000_000


def stamp(time_s: float) -> Time:
    """``builtin_interfaces/Time`` of a time in seconds (nanoseconds always in ``[0, 1e9)``)."""
    ns = round(time_s * _NS)
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def seconds(t: Time) -> float:
    return t.sec + t.nanosec / _NS


def quaternion(yaw_rad: float) -> Quaternion:
    """The rotation by ``yaw_rad`` about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw_rad), w=math.cos(0.5 * yaw_rad))


def yaw(q: Quaternion) -> float:
    """Heading of a quaternion about +z, rad in ``(-π, π]`` (roll and pitch ignored)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def twist(speed_m_s: float, yaw_rate_rad_s: float) -> Twist:
    """``cmd_vel`` for a differential drive: forward speed and yaw rate in ``base_link``."""
    return Twist(linear=Vector3(x=speed_m_s), angular=Vector3(z=yaw_rate_rad_s))


def wheel_speeds(cmd: Twist, track_m: float) -> tuple[float, float]:
    """The rim speeds ``(V_r, V_l)`` that realise a ``cmd_vel`` (its lateral and 3-D parts ignored)."""
    half = 0.5 * track_m * cmd.angular.z
    return cmd.linear.x + half, cmd.linear.x - half


@dataclass(frozen=True)
class OdomSample:
    """One odometry reading: pose in the message's frame, body rates, time of measurement."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_m_s: float
    yaw_rate_rad_s: float
    stamp_s: float
    frame_id: str


def odometry(
    pose: tuple[float, float, float],
    speed_m_s: float,
    yaw_rate_rad_s: float,
    time_s: float,
    *,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
) -> Odometry:
    """``nav_msgs/Odometry`` of a planar robot; the twist is in ``child_frame_id`` as REP 105 says."""
    x, y, heading = pose
    return Odometry(
        header=Header(stamp=stamp(time_s), frame_id=frame_id),
        child_frame_id=child_frame_id,
        pose=PoseWithCovariance(pose=Pose(position=Point(x=x, y=y), orientation=quaternion(heading))),
        twist=TwistWithCovariance(twist=twist(speed_m_s, yaw_rate_rad_s)),
    )


def odom_sample(msg: Odometry) -> OdomSample:
    """The planar reading of an odometry message.

    Raises:
        FormatError: a non-finite pose or twist (a driver fault must not become a command).
    """
    p = msg.pose.pose
    values = (
        p.position.x,
        p.position.y,
        yaw(p.orientation),
        msg.twist.twist.linear.x,
        msg.twist.twist.angular.z,
    )
    if not all(math.isfinite(v) for v in values):
        raise FormatError(f"odometry with a non-finite pose or twist: {values}")
    return OdomSample(*values, stamp_s=seconds(msg.header.stamp), frame_id=msg.header.frame_id)


def compose(
    frame_pose: tuple[float, float, float], pose: tuple[float, float, float]
) -> tuple[float, float, float]:
    """``pose`` given in a frame whose own pose is ``frame_pose`` (e.g. ``odom`` in ``map``), in the
    outer frame."""
    fx, fy, fh = frame_pose
    x, y, h = pose
    c, s = math.cos(fh), math.sin(fh)
    return fx + c * x - s * y, fy + s * x + c * y, math.remainder(fh + h, math.tau)


def extrapolate(
    pose: tuple[float, float, float], speed_m_s: float, yaw_rate_rad_s: float, dt_s: float
) -> tuple[float, float, float]:
    """Where a robot at ``pose`` is ``dt_s`` later holding its twist (the exact arc of a unicycle)."""
    x, y, h = pose
    turn = yaw_rate_rad_s * dt_s
    if abs(turn) < 1e-9:
        # The arc's chord formula divides by the turn; a straight line is its limit.
        return x + speed_m_s * dt_s * math.cos(h), y + speed_m_s * dt_s * math.sin(h), h
    r = speed_m_s / yaw_rate_rad_s
    return (
        x + r * (math.sin(h + turn) - math.sin(h)),
        y - r * (math.cos(h + turn) - math.cos(h)),
        math.remainder(h + turn, math.tau),
    )


def path_from_poses(
    points_m: FloatArray, headings_rad: FloatArray, time_s: float, frame_id: str = "map"
) -> Path:
    """``nav_msgs/Path`` through ``(N, 2)`` points with a heading each."""
    header = Header(stamp=stamp(time_s), frame_id=frame_id)
    return Path(
        header=header,
        poses=[
            PoseStamped(
                header=header,
                pose=Pose(position=Point(x=float(x), y=float(y)), orientation=quaternion(float(h))),
            )
            for (x, y), h in zip(points_m, headings_rad, strict=True)
        ],
    )


def path_from_segments(segments_m: FloatArray, time_s: float, *, points_per_segment: int = 16) -> Path:
    """A piecewise cubic Bezier path ``(K, 4, 2)`` sampled for RViz, each pose along the tangent."""
    idx, t = sample_parameters(segments_m.shape[0], points_per_segment)
    d = derivative(segments_m, idx, t)
    return path_from_poses(evaluate(segments_m, idx, t), np.arctan2(d[:, 1], d[:, 0]), time_s)


def poses_from_path(msg: Path) -> tuple[FloatArray, FloatArray, str]:
    """Points ``(N, 2)``, headings ``(N,)`` and frame of a path.

    Raises:
        FormatError: a non-finite pose.
    """
    pts = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses], dtype=np.float64).reshape(
        -1, 2
    )
    headings = np.array([yaw(p.pose.orientation) for p in msg.poses], dtype=np.float64)
    if not (np.isfinite(pts).all() and np.isfinite(headings).all()):
        raise FormatError("path with a non-finite pose")
    return pts, headings, msg.header.frame_id


def scan_points(msg: LaserScan, pose: tuple[float, float, float]) -> FloatArray:
    """The returns of a laser scan as ``(M, 2)`` points in the frame of ``pose`` (the scanner's pose),
    in scan order. Returns outside ``[range_min, range_max]`` or not finite mean "nothing there" and
    are dropped."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    angles = msg.angle_min + msg.angle_increment * np.arange(r.size)
    ok = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
    r, angles = r[ok], angles[ok]
    x, y, h = pose
    return np.column_stack([x + r * np.cos(h + angles), y + r * np.sin(h + angles)])


def scan_obstacles(
    msg: LaserScan, pose: tuple[float, float, float], *, gap_m: float = 0.25, max_radius_m: float = 1.0
) -> tuple[FloatArray, FloatArray]:
    """A laser scan as discs for the motor schemas: centres ``(M, 2)`` and radii ``(M,)``.

    The schemas take one repulsion per obstacle, from its nearest surface point (as for the map's
    walls and polygons); fed every return of a scan, an obstacle would push as many times as it has
    returns. So consecutive returns closer than ``gap_m`` form one obstacle, and its disc touches the
    obstacle's nearest return, with half the cluster's extent as radius (at most ``max_radius_m``: a
    wall), set behind that return as seen from the scanner.
    """
    pts = scan_points(msg, pose)
    if not len(pts):
        return np.zeros((0, 2)), np.zeros(0)
    breaks = np.flatnonzero(np.hypot(*np.diff(pts, axis=0).T) > gap_m) + 1
    scanner = np.array(pose[:2])
    clusters = np.split(pts, breaks)
    centres = np.empty((len(clusters), 2))
    radii = np.empty(len(clusters))
    for i, cluster in enumerate(clusters):
        rel = cluster - scanner
        d = np.hypot(*rel.T)
        j = int(np.argmin(d))
        r = float(np.clip(0.5 * np.hypot(*(cluster[-1] - cluster[0])), 0.05, max_radius_m))
        centres[i] = cluster[j] + (r / d[j]) * rel[j] if d[j] > 0 else cluster[j]
        radii[i] = r
    return centres, radii
