"""The live ROS 2 side of a run: a node ``/zswarm`` on rmw_zenoh's wire.

``zswarm run --ros2`` gives the world a bridge process of its own with its own Zenoh
session, apart from the swarm's router: by default a router listening on
``tcp/localhost:7447`` (where ROS 2's rmw_zenoh looks for ``rmw_zenohd``, so ROS 2 tools
connect to it as to their router and no ROS process is needed), or with ``--ros-connect``
a peer of an ``rmw_zenohd`` as rmw_zenoh's own sessions are (while it is not there, Zenoh
keeps trying: the run does not wait for it). The ROS side never reaches the swarm's keys.

The world hands the bridge each tick's state (the one trajectory.csv records), the events
and moved targets, from its tick loop, without waiting: the handle's queue is bounded and
drops ticks when the bridge is behind (``dropped_ticks``), and a sender thread does the
pipe's writing. The bridge publishes, per tick, ``/clock`` (the run's time), every
``/robot<id>/odom``, ``/tf``, every MARKER_EVERY_TICKS ticks ``/swarm/markers``, and each
event on ``/swarm/events`` (zswarm.protocol.ros2: the same messages as run.mcap), each as
CDR with rmw_zenoh's attachment, and declares the liveliness tokens of the node and its
publishers (``ros2 node list``, ``ros2 topic list``). With ``goals`` it also subscribes to
``/swarm/goal`` (``geometry_msgs/msg/PoseStamped``) and passes each goal it can decode to
the world (zswarm.world.goals), which applies it at a tick boundary; a goal it cannot
decode is logged and dropped. Nothing the ROS side does can stall the swarm: publishers
drop under congestion, and the world never waits on the bridge after it has started.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing
import os
import queue
import signal
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from zswarm.protocol.config import Obstacle

log = logging.getLogger("zswarm.world.ros2")

DEFAULT_ENDPOINT = "tcp/localhost:7447"
MARKER_EVERY_TICKS = 10
QUEUE_ITEMS = 512          # ticks and events held for a bridge that is behind; newer ticks dropped
READY_TIMEOUT_S = 60.0     # the bridge's start: imports, the typestore, its session
CLOSE_GRACE_S = 3.0


@dataclass(frozen=True, kw_only=True)
class Ros2Options:
    """``--ros2`` and its options: the ROS domain, where the bridge listens (a router) or
    connects (a client of ``rmw_zenohd``), and whether it takes goals."""
    domain: int = 0
    listen: str | None = DEFAULT_ENDPOINT
    connect: str | None = None
    goals: bool = False
    # a closed run that takes goals: the password of the ROS 2 side (security.add_ros2);
    # the bridge's router then admits only sessions that give it
    password: str | None = dataclasses.field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not 0 <= self.domain <= 232:
            raise ValueError(f"--ros-domain must be 0..232, got {self.domain}")
        if (self.listen is None) == (self.connect is None):
            raise ValueError("the ROS 2 bridge listens (--ros-endpoint) or connects (--ros-connect): "
                             "one of them")
        if self.password is not None and self.connect:
            raise ValueError("--ros-connect in a closed run that takes goals: the rmw_zenohd there "
                             "decides who may log in, not this run; give --ros-endpoint")
        for ep in (self.listen, self.connect):
            if ep is not None and "/" not in ep:
                raise ValueError(f"not a Zenoh endpoint: {ep!r} (expected e.g. tcp/localhost:7447)")

    def argv(self) -> list[str]:
        """The world's arguments that give it these options."""
        out = ["--ros2", "--ros2-domain", str(self.domain)]
        out += ["--ros2-listen", self.listen] if self.listen else ["--ros2-connect", str(self.connect)]
        return out + (["--ros2-goals"] if self.goals else [])


@dataclass(frozen=True, kw_only=True)
class BridgeSlice:
    """What the bridge is handed of the scenario: who, when, and what the markers draw."""
    ids: tuple[int, ...]
    dt_s: float
    obstacles: tuple[Obstacle, ...]
    target_m: tuple[float, float]
    edges: tuple[tuple[int, int, float], ...]

    @classmethod
    def of(cls, config: Any, edges: Any) -> BridgeSlice:
        """From the world's slice (zswarm.protocol.config.WorldConfig) and its edges."""
        return cls(ids=tuple(config.robot_ids), dt_s=config.dt_s,
                   obstacles=tuple(config.obstacles),
                   target_m=tuple(config.target_m), edges=tuple(tuple(e) for e in edges))


def session_config(opts: Ros2Options, dictionary: str | None = None) -> Any:
    """The bridge's session: a router on ``listen`` as ``rmw_zenohd`` is (gossip on, so
    ROS 2 peers find one another through it; multicast off), or a peer connecting to the
    ``rmw_zenohd`` at ``connect`` as rmw_zenoh's own sessions do (it listens on an
    ephemeral port, of loopback when the router is local, for the peers gossip sends)."""
    import zenoh
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/shared_memory/enabled", "false")
    if opts.listen:
        conf.insert_json5("mode", '"router"')
        conf.insert_json5("listen/endpoints", json.dumps([opts.listen]))
        if dictionary is not None:              # a closed run's: one user, the ROS 2 side
            conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(dictionary))
    else:                 # a peer as rmw_zenoh's nodes are: gossip through the router
        conf.insert_json5("mode", '"peer"')                    # finds them, they connect here
        conf.insert_json5("connect/endpoints", json.dumps([opts.connect]))
        from zswarm.protocol.session import beyond_loopback
        local = not beyond_loopback([str(opts.connect)])
        conf.insert_json5("listen/endpoints", json.dumps(["tcp/localhost:0" if local else "tcp/0.0.0.0:0"]))
        conf.insert_json5("scouting/gossip/enabled", "true")
        conf.insert_json5("connect/exit_on_failure", "false")
    return conf


class _Node:
    """The node ``/zswarm`` in the bridge process: its publishers and their tokens."""

    def __init__(self, session: Any, view: BridgeSlice, opts: Ros2Options, goal_to: Any) -> None:
        import zenoh

        from zswarm.protocol import ros2
        from zswarm.protocol.keys import Ros2Keys
        self.zenoh, self.ros2 = zenoh, ros2
        self.session, self.view = session, view
        self.msgs = ros2.Messages()
        zid = str(session.info.zid())
        self.keys = Ros2Keys(opts.domain, zid)
        self.zid = zid
        self.tokens = [session.liveliness().declare_token(self.keys.node_token())]
        self.pubs: dict[str, tuple[Any, bytes, list[int]]] = {}
        self.entity = 0
        for rid in view.ids:
            self._publisher(f"/robot{rid}/odom", ros2.ODOM)
        for topic, kind in (("/tf", ros2.TF), ("/clock", ros2.CLOCK), ("/swarm/markers", ros2.MARKERS),
                            ("/swarm/events", ros2.STRING)):
            self._publisher(topic, kind)
        self.target = view.target_m
        self.goal_sub = None
        if goal_to is not None:
            h = ros2.type_hash(ros2.POSE_STAMPED)
            self.entity += 1
            self.tokens.append(session.liveliness().declare_token(
                self.keys.endpoint_token(self.entity, "MS", "/swarm/goal", ros2.POSE_STAMPED, h)))
            self.goal_sub = session.declare_subscriber(
                self.keys.topic("/swarm/goal", ros2.POSE_STAMPED, h), goal_to)

    def _publisher(self, topic: str, msg_type: str) -> None:
        h = self.ros2.type_hash(msg_type)
        self.entity += 1
        self.tokens.append(self.session.liveliness().declare_token(
            self.keys.endpoint_token(self.entity, "MP", topic, msg_type, h)))
        pub = self.session.declare_publisher(self.keys.topic(topic, msg_type, h),
                                             congestion_control=self.zenoh.CongestionControl.DROP)
        self.pubs[topic] = (pub, self.ros2.gid(self.zid, self.entity), [0])

    def put(self, topic: str, msg: Any, msg_type: str) -> None:
        pub, gid, seq = self.pubs[topic]
        pub.put(self.msgs.cdr(msg, msg_type), encoding=self.zenoh.Encoding.APPLICATION_CDR,
                attachment=self.ros2.attachment(seq[0], time.time_ns(), gid))
        seq[0] += 1

    def tick(self, tick: int, state: np.ndarray) -> None:
        ros2, m = self.ros2, self.msgs
        ns = round(tick * self.view.dt_s * 1e9)
        self.put("/clock", m.clock(ns), ros2.CLOCK)
        rows = state.tolist()
        for rid, (x, y, th, v, w) in zip(self.view.ids, rows, strict=True):
            self.put(f"/robot{rid}/odom", m.odometry(ns, rid, x, y, th, v, w), ros2.ODOM)
        poses = [(rid, r[0], r[1], r[2]) for rid, r in zip(self.view.ids, rows, strict=True)]
        self.put("/tf", m.tf(ns, poses), ros2.TF)
        if tick % MARKER_EVERY_TICKS == 0:
            xy = {rid: (r[0], r[1]) for rid, r in zip(self.view.ids, rows, strict=True)}
            self.put("/swarm/markers", m.markers(ns, self.view.obstacles, self.target, self.view.edges, xy),
                     ros2.MARKERS)

    def event(self, ev: Mapping[str, Any]) -> None:
        self.put("/swarm/events", self.msgs.text(str(ev.get("text", ev.get("kind", "")))), self.ros2.STRING)

    def close(self) -> None:
        for t in self.tokens:
            t.undeclare()


def _bridge(view: BridgeSlice, opts: Ros2Options, conn: Connection) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)        # the world decides when it ends
    from zswarm.protocol import lifetime
    lifetime.die_with_parent()
    os.nice(5)
    import setproctitle
    where = opts.listen or opts.connect
    setproctitle.setproctitle(f"zswarm ros2 bridge (domain {opts.domain}, {where})")
    lifetime.log_lines("zswarm.world.ros2", "[ros2] ")
    import zenoh
    lock = threading.Lock()

    def goal_to(sample: Any) -> None:
        from zswarm.protocol import ros2
        try:
            ros2.read_attachment(sample.attachment.to_bytes() if sample.attachment else b"")
            x, y = ros2.goal_xy(sample.payload.to_bytes())
        except ValueError as exc:
            with lock:
                conn.send(("refused", str(exc)))
            return
        with lock:
            conn.send(("goal", (x, y)))

    def why(exc: Exception) -> str:
        text = str(exc).splitlines()[0] if str(exc) else ""
        return f"{type(exc).__name__}: {text}"
    dictionary = None
    if opts.password is not None:       # on no disk (security.private_file)
        from zswarm.protocol import security
        dictionary = security.private_file(f"{security.ROS2_USER}:{opts.password}\n", "zswarm-ros2-users-")
    try:
        session = zenoh.open(session_config(opts, dictionary))
        node = _Node(session, view, opts, goal_to if opts.goals else None)
    except Exception as exc:                          # told to the world in one line
        conn.send(("error", why(exc)))
        return
    finally:
        if dictionary is not None:
            from zswarm.protocol import security
            security.forget(dictionary)
    if opts.connect and not list(session.info.routers_zid()):
        log.warning("no rmw_zenohd at %s yet: the run goes on, and the bridge joins it when it "
                    "is there", opts.connect)
    with lock:
        conn.send(("ready", node.zid))
    try:
        while True:
            try:
                items = conn.recv()
            except (EOFError, OSError):
                return
            for kind, item in items:
                if kind == "tick":
                    node.tick(item[0], item[1])
                elif kind == "event":
                    node.event(item)
                elif kind == "target":
                    node.target = item
                elif kind == "close":
                    return
    finally:
        try:
            node.close()
            session.close()
        except Exception:
            pass


class Ros2Bridge:
    """The world's handle on its ROS 2 bridge: ``tick``, ``event`` and ``target`` never
    block; ``goals()`` the goals that came since the last call; ``close`` is bounded."""

    def __init__(self, view: BridgeSlice, opts: Ros2Options) -> None:
        self.opts = opts
        self.dropped_ticks = 0
        self.sent_ticks = 0
        self.refused_goals = 0
        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_bridge, args=(view, opts, child), name="zswarm-ros2", daemon=True)
        self.proc.start()
        child.close()
        try:
            answer = self.conn.recv() if self.conn.poll(READY_TIMEOUT_S) else ("error", "no answer")
        except (EOFError, OSError):
            answer = ("error", "it exited")
        if answer[0] != "ready":
            self.proc.kill()
            where = opts.listen or opts.connect
            raise RuntimeError(f"the ROS 2 bridge could not start on {where}: {answer[1]}")
        self.zid = answer[1]
        self.outbox: queue.Queue[Any] = queue.Queue(maxsize=QUEUE_ITEMS)
        self.goals_in: queue.SimpleQueue[tuple[float, float]] = queue.SimpleQueue()
        self.sender = threading.Thread(target=self._sender, name="ros2-sender", daemon=True)
        self.receiver = threading.Thread(target=self._receiver, name="ros2-receiver", daemon=True)
        self.sender.start()
        self.receiver.start()

    def _sender(self) -> None:
        while True:
            items = [self.outbox.get()]
            while len(items) < 64:
                try:
                    items.append(self.outbox.get_nowait())
                except queue.Empty:
                    break
            try:
                self.conn.send(items)
            except (BrokenPipeError, OSError):     # the bridge is gone: the run goes on
                pass
            if any(kind == "close" for kind, _ in items):
                return

    def _receiver(self) -> None:
        while True:
            try:
                kind, item = self.conn.recv()
            except (EOFError, OSError):
                return
            if kind == "goal":
                self.goals_in.put(item)
            elif kind == "refused":
                self.refused_goals += 1
                log.warning("a goal on /swarm/goal was refused: %s", item)

    def _put(self, kind: str, item: Any) -> bool:
        try:
            self.outbox.put_nowait((kind, item))
            return True
        except queue.Full:
            return False

    def tick(self, tick: int, state: np.ndarray) -> None:
        """The state at ``tick`` (not modified later)."""
        if self._put("tick", (tick, state)):
            self.sent_ticks += 1
        else:
            self.dropped_ticks += 1

    def event(self, ev: Mapping[str, Any]) -> None:
        self._put("event", dict(ev))

    def target(self, x_m: float, y_m: float) -> None:
        self._put("target", (x_m, y_m))

    def goals(self) -> list[tuple[float, float]]:
        out = []
        while True:
            try:
                out.append(self.goals_in.get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        from zswarm.world.live import close_feed
        close_feed(self.outbox, self.sender, self.proc, self.conn, CLOSE_GRACE_S)

    def summary(self) -> dict[str, Any]:
        """summary.json's ``ros2``: where it was, what it sent and dropped."""
        return {"domain": self.opts.domain, "listen": self.opts.listen, "connect": self.opts.connect,
                "goals": self.opts.goals, "ticks_sent": self.sent_ticks,
                "ticks_dropped": self.dropped_ticks, "goals_refused": self.refused_goals}
