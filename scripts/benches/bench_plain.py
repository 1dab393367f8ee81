"""The benchmark's baseline: a plain lockstep loop of the same message pattern as a zswarm
run, with trivial maths.

A world process (the Zenoh router, our hub settings) puts ``state/i`` to each of N robot
processes (clients, our client settings, tcp loopback, BLOCK congestion control). Each
robot puts ``pose/i``, waits (callback subscribers, a condition variable) for the tick
k-1 poses of its formation neighbours (the scenario's, so the pattern is zswarm's own),
computes a trivial force with numpy and puts ``cmd/i``; the world waits for the N
commands. No scenario, no codec checks, no fault layer, no recording.

    python -m zswarm.benches.bench_plain SCENARIO --ticks T [--warm W]

prints one JSON line: ``tick_ms`` (median over the measured ticks, like zswarm's
``loop_wall_s / ticks`` it is a mean; both are given) and ``cpu_ms_per_robot_tick`` (the
CPU of every process over the measured ticks, over N x ticks). Robots measure their own
CPU over the measured ticks and report it on ``report/<i>``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import msgpack
import zenoh

from zswarm import IMPORT_ROOT
from zswarm.protocol.keys import Keys

RUN_ID = "bench-plain"
BLOCK = zenoh.CongestionControl.BLOCK


class Inbox:
    """Latest messages per robot under one condition variable (callbacks only store)."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.got: dict[int, int] = {}         # robot -> newest tick
        self.extra: dict[int, object] = {}

    def put(self, rid: int, tick: int, extra=None) -> None:
        with self.cond:
            if tick > self.got.get(rid, -2):
                self.got[rid] = tick
            if extra is not None:
                self.extra[rid] = extra
            self.cond.notify()

    def wait_all(self, rids, tick: int, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while any(self.got.get(r, -2) < tick for r in rids):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise RuntimeError(f"plain loop: no message of tick {tick} from "
                                       f"{[r for r in rids if self.got.get(r, -2) < tick]}")
                self.cond.wait(left)


class RobotLinks(NamedTuple):
    """A plain robot's subscribers (its state, its neighbours' poses), publishers and token."""
    subs: list[Any]
    pose: zenoh.Publisher
    cmd: zenoh.Publisher
    report: zenoh.Publisher
    token: Any

    @classmethod
    def open(cls, session: zenoh.Session, rid: int, neighbours: list[int],
             on_state: Callable[[zenoh.Sample], None], on_pose: Callable[[zenoh.Sample], None]) -> RobotLinks:
        keys = Keys(RUN_ID)
        subs = [session.declare_subscriber(keys.state(rid), on_state)]
        subs += [session.declare_subscriber(keys.pose(j), on_pose) for j in neighbours]

        def publisher(key: str) -> zenoh.Publisher:
            return session.declare_publisher(key, congestion_control=BLOCK)
        return cls(subs=subs, pose=publisher(keys.pose(rid)), cmd=publisher(keys.cmd(rid)),
                   report=publisher(keys.report(rid)),
                   token=session.liveliness().declare_token(keys.alive_robot(rid)))

    def close(self, report: bytes) -> None:
        """Its report out (given time to leave before the session closes), then undeclared."""
        self.report.put(report)
        time.sleep(0.5)
        self.token.undeclare()
        for s in self.subs:
            s.undeclare()


def robot(rid: int, neighbours: list[int], endpoint: str, ticks: int, warm: int) -> None:
    import numpy as np

    from zswarm.protocol.session import client_config
    states, poses = Inbox(), Inbox()
    latest: dict[int, list] = {}

    def on_state(sample):
        body = msgpack.unpackb(sample.payload.to_bytes())
        latest[-1] = body
        states.put(0, body[0])

    def on_pose(sample):
        body = msgpack.unpackb(sample.payload.to_bytes())
        latest[body[1]] = body
        poses.put(body[1], body[0])

    with zenoh.open(client_config([endpoint])) as session:
        links = RobotLinks.open(session, rid, neighbours, on_state, on_pose)
        pub_pose, pub_cmd = links.pose, links.cmd
        cpu0 = 0.0
        for k in range(warm + ticks):
            states.wait_all([0], k)
            if k == warm:
                cpu0 = time.process_time()
            st = latest[-1]
            pub_pose.put(msgpack.packb([k, rid, *st[2:]]))
            if k > 0:
                poses.wait_all(neighbours, k - 1)
            own = np.array(st[2:4])
            others = np.array([latest[j][2:4] if j in latest else st[2:4] for j in neighbours]
                              or np.zeros((0, 2)))
            force = (others - own).sum(axis=0) * 0.1
            pub_cmd.put(msgpack.packb([k, rid, float(force[0]), float(force[1])]))
        links.close(msgpack.packb([rid, time.process_time() - cpu0]))


class Hub:
    """The plain loop's world side, shared by its lockstep and realtime forms: the router
    session (our hub settings), its subscribers (commands, reports, robots' liveliness), a
    state publisher per robot, and a process of ``module --robot ID`` per robot (with its
    formation neighbours and ``robot_args``), ready when the block begins. ``cmds``: the
    newest command tick of each robot; ``reports``: each robot's report after its id."""

    def __init__(self, scenario: str, module: str, robot_args: list[str]) -> None:
        from zswarm.protocol import scenario as scn
        self.sc = scn.load(scenario)
        self.ids = scn.robot_ids(self.sc)
        self.module, self.robot_args = module, robot_args
        self.cmds, self.reports, self.ready = Inbox(), Inbox(), Inbox()

    def __enter__(self) -> Hub:
        from zswarm.protocol import formation
        from zswarm.protocol.session import free_tcp_endpoint, hub_config
        keys = Keys(RUN_ID)
        endpoint = free_tcp_endpoint()

        def on_cmd(sample: zenoh.Sample) -> None:
            body = msgpack.unpackb(sample.payload.to_bytes())
            self.cmds.put(body[1], body[0])

        def on_report(sample: zenoh.Sample) -> None:
            body = msgpack.unpackb(sample.payload.to_bytes())
            self.reports.put(body[0], 0, body[1:])

        def on_alive(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                self.ready.put(keys.robot_id_of(str(sample.key_expr)), 0)
        env = dict(os.environ, PYTHONPATH=IMPORT_ROOT, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        self.session = zenoh.open(hub_config([endpoint]))
        s = self.session
        self.subs = [s.declare_subscriber(keys.cmd_all, on_cmd),
                     s.declare_subscriber(keys.report_all, on_report),
                     s.liveliness().declare_subscriber(keys.alive_robot_all, on_alive, history=True)]
        self.pubs = {rid: s.declare_publisher(keys.state(rid), congestion_control=BLOCK) for rid in self.ids}
        self.procs: list[subprocess.Popen[bytes]] = []
        try:
            for rid in self.ids:
                nb = sorted(formation.neighbours(self.sc, rid))
                self.procs.append(subprocess.Popen(
                    [sys.executable, "-m", self.module, "--robot", str(rid),
                     "--neighbours", ",".join(map(str, nb)), "--connect", endpoint,
                     *self.robot_args], env=env))
            self.ready.wait_all(self.ids, 0, timeout_s=120.0)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        for sub in self.subs:
            sub.undeclare()
        self.session.close()


def world(scenario: str, ticks: int, warm: int) -> dict:
    with Hub(scenario, "zswarm.benches.bench_plain", ["--ticks", str(ticks), "--warm", str(warm)]) as hub:
        ids, pubs, cmds = hub.ids, hub.pubs, hub.cmds
        state = {rid: [float(r["start_m"][0]), float(r["start_m"][1]), float(r["heading_rad"]), 0.0, 0.0]
                 for rid, r in zip(ids, hub.sc["robots"], strict=True)}
        durations = []
        cpu0 = t_start = 0.0
        for k in range(warm + ticks):
            if k == warm:
                cpu0, t_start = time.process_time(), time.perf_counter()
            t0 = time.perf_counter()
            for rid in ids:
                pubs[rid].put(msgpack.packb([k, rid, *state[rid], k * 0.05]))
            cmds.wait_all(ids, k)
            durations.append(time.perf_counter() - t0)
        loop_s = time.perf_counter() - t_start
        world_cpu = time.process_time() - cpu0
        hub.reports.wait_all(ids, 0)
        robots_cpu = sum(extra[0] for extra in hub.reports.extra.values())
    n = len(ids)
    measured = durations[warm:]
    return {"n": n, "ticks": ticks, "tick_ms": 1000.0 * loop_s / ticks,
            "tick_ms_median": 1000.0 * statistics.median(measured),
            "cpu_ms_per_robot_tick": 1000.0 * (world_cpu + robots_cpu) / (n * ticks),
            "world_cpu_ms_per_tick": 1000.0 * world_cpu / ticks,
            "robot_cpu_ms_per_robot_tick": 1000.0 * robots_cpu / (n * ticks)}


def robot_arguments(ap: argparse.ArgumentParser) -> None:
    """What a world passes its robot processes (``Hub``): its id, neighbours and endpoint."""
    ap.add_argument("scenario", nargs="?")
    ap.add_argument("--warm", type=int, default=20)
    ap.add_argument("--robot", type=int)
    ap.add_argument("--neighbours", default="")
    ap.add_argument("--connect")


def neighbours_of(args: argparse.Namespace) -> list[int]:
    return [int(j) for j in args.neighbours.split(",") if j]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="zswarm.benches.bench_plain", description=__doc__.splitlines()[0])
    robot_arguments(ap)
    ap.add_argument("--ticks", type=int, default=200)
    args = ap.parse_args(argv)
    if args.robot is not None:
        robot(args.robot, neighbours_of(args), args.connect, args.ticks, args.warm)
        return 0
    print(json.dumps(world(args.scenario, args.ticks, args.warm)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
