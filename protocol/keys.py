"""Every Zenoh key expression zswarm uses is built here, and nowhere else.

Layout, all under ``zswarm/<run_id>/``:

====================  =========================  ===================================
key                   publisher -> subscriber    message
====================  =========================  ===================================
state/<id>            world -> agent <id>        RobotState (the robot's odometry)
pose/<id>             agent <id> -> neighbours   Pose (robot-to-robot broadcast)
cmd/<id>              agent <id> -> world        Command (actuation only)
report/<id>           agent <id> -> world        Report (diagnostics, link counters; per flush)
events                world -> anyone            Event
status                world -> anyone            Status
alive/world           liveliness token of the world
alive/robot/<id>      liveliness token of agent <id>
alive/launcher        liveliness token of the launcher
====================  =========================  ===================================

The ROS 2 side (``zswarm run --ros2``, zswarm.world.ros2) speaks rmw_zenoh's layout
instead, built by ``Ros2Keys``: data on ``<domain>/<topic>/<pkg>::msg::dds_::<Type>_/<hash>``
and liveliness tokens under ``@ros2_lv/<domain>/<zid>/...`` (rmw_zenoh's docs/design.md).
"""
from __future__ import annotations

import re

from zswarm.protocol.messages import ProtocolError, R, decode

ROOT = "zswarm"
_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class KeyError_(ValueError):
    """A key that does not belong to this run's layout."""


class Keys:
    """The key expressions of one run. ``run_id`` keeps two runs apart on one router."""

    def __init__(self, run_id: str) -> None:
        if not isinstance(run_id, str) or not _RUN_ID.match(run_id):
            raise ValueError(f"run id must match [A-Za-z0-9_-]{{1,64}}, got {run_id!r}")
        self.run_id = run_id
        self.base = f"{ROOT}/{run_id}"
        self._ids: dict[str, int] = {}         # robot_id_of's answers: each key parsed once

    # data
    def state(self, robot_id: int) -> str:
        return f"{self.base}/state/{int(robot_id)}"

    def pose(self, robot_id: int) -> str:
        return f"{self.base}/pose/{int(robot_id)}"

    def cmd(self, robot_id: int) -> str:
        return f"{self.base}/cmd/{int(robot_id)}"

    @property
    def cmd_all(self) -> str:
        return f"{self.base}/cmd/*"

    def report(self, robot_id: int) -> str:
        return f"{self.base}/report/{int(robot_id)}"

    @property
    def report_all(self) -> str:
        return f"{self.base}/report/*"

    @property
    def pose_all(self) -> str:
        return f"{self.base}/pose/*"

    @property
    def events(self) -> str:
        return f"{self.base}/events"

    @property
    def status(self) -> str:
        return f"{self.base}/status"

    # liveliness
    @property
    def alive_world(self) -> str:
        return f"{self.base}/alive/world"

    @property
    def alive_launcher(self) -> str:
        return f"{self.base}/alive/launcher"

    def alive_robot(self, robot_id: int) -> str:
        return f"{self.base}/alive/robot/{int(robot_id)}"

    @property
    def alive_robot_all(self) -> str:
        return f"{self.base}/alive/robot/*"

    @property
    def alive_all(self) -> str:
        return f"{self.base}/alive/**"

    # parsing
    def decode_robot_message(self, payload: bytes, cls: type[R], *, key: str | None = None,
                             robot_id: int | None = None) -> R:
        """Decode a per-robot message and check that it names its robot: the one of ``key``
        (the key it came on), or ``robot_id`` when the subscriber already knows it (its
        key is then not read). Raises zswarm.protocol.messages.ProtocolError for anything
        else."""
        try:
            rid = self.robot_id_of(str(key)) if robot_id is None else robot_id
        except KeyError_ as exc:
            raise ProtocolError(str(exc)) from None
        msg = decode(payload, cls)
        if msg.robot_id != rid:
            raise ProtocolError(f"{cls.KIND}: robot_id {msg.robot_id} on the key of robot {rid}")
        return msg

    ID_CACHE = 4096        # keys remembered (a flood of made-up keys cannot grow it further)

    def robot_id_of(self, key: str) -> int:
        """The robot id in the last chunk of a per-robot key (state/pose/cmd/alive/robot)."""
        key = str(key)
        rid = self._ids.get(key)
        if rid is not None:
            return rid
        head, _, last = key.rpartition("/")
        if not head.startswith(self.base + "/") or not last.isdigit() or len(last) > 9:
            raise KeyError_(f"not a per-robot key of run {self.run_id}: {key!r}")
        rid = int(last)
        if len(self._ids) < self.ID_CACHE:
            self._ids[key] = rid
        return rid


ROS2_ADMIN = "@ros2_lv"
# rmw_zenoh's encoding of the default QoS (reliable, volatile, keep last 10): every field
# at its default is left empty but the depth
ROS2_DEFAULT_QOS = "::,10:,:,:,,"


def ros2_mangle(name: str) -> str:
    """A name inside a liveliness token: every ``/`` as ``%`` (the empty name: ``%``)."""
    return name.replace("/", "%") if name else "%"


def ros2_dds_type(msg_type: str) -> str:
    """``nav_msgs/msg/Odometry`` as rmw_zenoh names it: ``nav_msgs::msg::dds_::Odometry_``."""
    pkg, kind, name = msg_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


class Ros2Keys:
    """rmw_zenoh's keys for one node of one session: ``zid`` the session's Zenoh id (as
    text), ``domain`` the ROS domain id."""

    def __init__(self, domain: int, zid: str, *, namespace: str = "/", node: str = "zswarm",
                 node_id: int = 0) -> None:
        if not 0 <= domain <= 232:
            raise ValueError(f"ROS domain id must be 0..232, got {domain}")
        self.domain, self.zid, self.namespace, self.node, self.node_id = domain, zid, namespace, node, node_id

    def topic(self, topic: str, msg_type: str, type_hash: str) -> str:
        """The data key of a topic (``/robot1/odom``) of a type with its RIHS01 hash."""
        return f"{self.domain}/{topic.strip('/')}/{ros2_dds_type(msg_type)}/{type_hash}"

    def _entity(self, entity_id: int, kind: str) -> str:
        return (f"{ROS2_ADMIN}/{self.domain}/{self.zid}/{self.node_id}/{entity_id}/{kind}/%/"
                f"{ros2_mangle(self.namespace)}/{ros2_mangle(self.node)}")

    def node_token(self) -> str:
        """The node's liveliness token (``ros2 node list``)."""
        return self._entity(self.node_id, "NN")

    def endpoint_token(self, entity_id: int, kind: str, topic: str, msg_type: str, type_hash: str,
                       qos: str = ROS2_DEFAULT_QOS) -> str:
        """A publisher's (``MP``) or subscription's (``MS``) liveliness token (``ros2
        topic list``)."""
        if kind not in ("MP", "MS"):
            raise ValueError(f"an endpoint is MP or MS, got {kind!r}")
        return (f"{self._entity(entity_id, kind)}/{ros2_mangle(topic)}/{ros2_dds_type(msg_type)}/"
                f"{type_hash}/{qos}")
