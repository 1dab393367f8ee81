"""A run's ROS 2 messages and rmw_zenoh's sample attachment: pure, no I/O.

The messages are rosbags' classes (its typestore of ROS 2 Jazzy gives the classes, their
definitions, their RIHS01 type hashes and the CDR serializer), the same for run.mcap
(zswarm.views.outputs.mcap) and the live ROS 2 bridge (zswarm.world.ros2):

- ``/robot<id>/odom``: ``nav_msgs/msg/Odometry`` (frame ``map``, child ``robot<id>``;
  pose x, y and the heading as a yaw quaternion; twist: v forward, omega);
- ``/tf``: ``tf2_msgs/msg/TFMessage``, map -> robot<id> for every robot;
- ``/swarm/markers``: ``visualization_msgs/msg/MarkerArray``: obstacles (cylinders), the
  target (a sphere) and the desired formation edges (a line list);
- ``/swarm/events``: ``std_msgs/msg/String``; ``/clock``: ``rosgraph_msgs/msg/Clock``;
- ``/swarm/goal`` (taken, not sent): ``geometry_msgs/msg/PoseStamped``.

Stamps are the run's clock: tick x dt from 0.
"""
from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Iterable, Sequence
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from zswarm.protocol.config import Obstacle

FRAME = "map"
ODOM = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
MARKERS = "visualization_msgs/msg/MarkerArray"
STRING = "std_msgs/msg/String"
CLOCK = "rosgraph_msgs/msg/Clock"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
GID_BYTES = 16
ATTACHMENT_BYTES = 8 + 8 + 1 + GID_BYTES


class GoalError(ValueError):
    """A goal message that cannot move the target (named in the message)."""


@cache
def typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(msg_type: str) -> str:
    """``RIHS01_<sha256>``: the type hash rmw_zenoh puts in its keys."""
    return str(typestore().hash_rihs01(msg_type))


def gid(zid: str, entity_id: int) -> bytes:
    """A publisher's 16-byte id, unique per (session, entity)."""
    return hashlib.blake2b(f"{zid}/{entity_id}".encode(), digest_size=GID_BYTES).digest()


def attachment(seq: int, timestamp_ns: int, publisher_gid: bytes) -> bytes:
    """rmw_zenoh's attachment: int64 sequence number, int64 source timestamp [ns], the
    gid's length (one byte, 16), the gid. rmw_zenoh drops a sample without it."""
    if len(publisher_gid) != GID_BYTES:
        raise ValueError(f"a gid is {GID_BYTES} bytes, got {len(publisher_gid)}")
    return struct.pack("<qqB", seq, timestamp_ns, GID_BYTES) + publisher_gid


def read_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, gid); ValueError if it is not one."""
    if len(raw) != ATTACHMENT_BYTES or raw[16] != GID_BYTES:
        raise ValueError(f"not an rmw_zenoh attachment ({len(raw)} bytes)")
    seq, ts = struct.unpack_from("<qq", raw)
    return seq, ts, bytes(raw[17:])


def goal_xy(payload: bytes) -> tuple[float, float]:
    """The position of a CDR ``geometry_msgs/msg/PoseStamped``; GoalError if it is not
    one or not finite."""
    try:
        msg = typestore().deserialize_cdr(payload, POSE_STAMPED)
        x, y = float(msg.pose.position.x), float(msg.pose.position.y)
    except Exception as exc:
        raise GoalError(f"not a geometry_msgs/msg/PoseStamped ({type(exc).__name__})") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise GoalError(f"goal position is not finite: ({x}, {y})")
    return x, y


class Messages:
    """The run's ROS 2 messages, built with rosbags' classes; ``cdr`` serializes one."""

    def __init__(self) -> None:
        self.store = typestore()
        self.ts = self.store.types
        self.zero36 = np.zeros(36, dtype=np.float64)

    def cdr(self, msg: Any, msg_type: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, msg_type))

    def stamp(self, ns: int) -> Any:
        return self.ts["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, ns: int) -> Any:
        return self.ts["std_msgs/msg/Header"](stamp=self.stamp(ns), frame_id=FRAME)

    def point(self, x: float, y: float, z: float = 0.0) -> Any:
        return self.ts["geometry_msgs/msg/Point"](x=x, y=y, z=z)

    def yaw(self, theta_rad: float) -> Any:
        return self.ts["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta_rad / 2),
                                                       w=math.cos(theta_rad / 2))

    def vec(self, x: float, y: float, z: float) -> Any:
        return self.ts["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def odometry(self, ns: int, rid: int, x: float, y: float, th: float, v: float, w: float) -> Any:
        t = self.ts
        pose = t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](position=self.point(x, y), orientation=self.yaw(th)),
            covariance=self.zero36)
        twist = t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=self.vec(v, 0.0, 0.0), angular=self.vec(0.0, 0.0, w)),
            covariance=self.zero36)
        return t[ODOM](header=self.header(ns), child_frame_id=f"robot{rid}", pose=pose, twist=twist)

    def tf(self, ns: int, rows: Iterable[tuple[int, float, float, float]]) -> Any:
        t = self.ts
        return t[TF](transforms=[
            t["geometry_msgs/msg/TransformStamped"](
                header=self.header(ns), child_frame_id=f"robot{rid}",
                transform=t["geometry_msgs/msg/Transform"](translation=self.vec(x, y, 0.0),
                                                           rotation=self.yaw(th)))
            for rid, x, y, th in rows])

    def marker(self, ns: int, *, space: str, mid: int, kind: int, xyz: Sequence[float] = (0.0, 0.0, 0.0),
               scale: Sequence[float] = (1.0, 1.0, 1.0), rgba: Sequence[float] = (1.0, 1.0, 1.0, 1.0),
               points: Iterable[tuple[float, float]] = ()) -> Any:
        t = self.ts
        m = t["visualization_msgs/msg/Marker"]
        return m(header=self.header(ns), ns=space, id=mid, type=kind, action=m.ADD,
                 pose=t["geometry_msgs/msg/Pose"](position=self.point(*xyz), orientation=self.yaw(0.0)),
                 scale=self.vec(*scale),
                 color=t["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
                 lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
                 points=[self.point(px, py) for px, py in points], colors=[], texture_resource="",
                 texture=t["sensor_msgs/msg/CompressedImage"](header=self.header(ns), format="",
                                                              data=np.zeros(0, dtype=np.uint8)),
                 uv_coordinates=[], text="", mesh_resource="",
                 mesh_file=t["visualization_msgs/msg/MeshFile"](filename="",
                                                                data=np.zeros(0, dtype=np.uint8)),
                 mesh_use_embedded_materials=False)

    def markers(self, ns: int, obstacles: Sequence[Obstacle], target_xy: Sequence[float],
                edges: Iterable[tuple[int, int, float]], xy: dict[int, tuple[float, float]]) -> Any:
        """The obstacles, the target, and the formation's edges drawn between the robots'
        positions ``xy``."""
        m = self.ts["visualization_msgs/msg/Marker"]
        out = [self.marker(ns, space="obstacles", mid=k, kind=m.CYLINDER, xyz=(*o.center_m, 0.25),
                           scale=(2 * o.radius_m, 2 * o.radius_m, 0.5), rgba=(0.4, 0.4, 0.4, 0.8))
               for k, o in enumerate(obstacles)]
        out.append(self.marker(ns, space="target", mid=0, kind=m.SPHERE,
                               xyz=(target_xy[0], target_xy[1], 0.0),
                               scale=(0.6, 0.6, 0.6), rgba=(0.86, 0.08, 0.24, 1.0)))
        pts = [p for i, j, _ in edges if i in xy and j in xy for p in (xy[i], xy[j])]
        out.append(self.marker(ns, space="formation", mid=0, kind=m.LINE_LIST, scale=(0.03, 0.0, 0.0),
                               rgba=(0.2, 0.2, 0.2, 0.7), points=pts))
        return self.ts[MARKERS](markers=out)

    def text(self, data: str) -> Any:
        return self.ts[STRING](data=data)

    def clock(self, ns: int) -> Any:
        return self.ts[CLOCK](clock=self.stamp(ns))

    def pose_stamped(self, ns: int, x: float, y: float) -> Any:
        t = self.ts
        return t[POSE_STAMPED](header=self.header(ns), pose=t["geometry_msgs/msg/Pose"](
            position=self.point(x, y), orientation=self.yaw(0.0)))
