"""The realtime baseline: the plain loop's message pattern (zswarm.benches.bench_plain) on a
wall clock, as a zswarm realtime run does it.

The world puts ``state/i`` to each of N robot processes every ``dt`` seconds of wall time
and waits for nothing; a robot answers each state at once with the poses it holds (its
formation neighbours'), puts ``pose/i`` (stamped with the wall time in ns) and ``cmd/i``.
What it measures, with the fields of zswarm's ``realtime`` summary as ``zswarm bench``
pools them: the age of each held pose when a robot decides (now - its stamp) and its
transit (arrival - stamp), per link p50 and p99, pooled as the median of the p50s and the
largest p99; ``late_command_share``, the robot-ticks whose command had not come when the
next tick began; ``tick_overruns``, the ticks the world began later than one period after
their time; and ``cpu_cores``, the CPU of every process over the wall time measured.

    python -m zswarm.benches.bench_plain_realtime SCENARIO --dt 0.1 --seconds 10 [--warm W]

prints one JSON line.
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
from typing import Any

import msgpack
import zenoh

from zswarm import IMPORT_ROOT
from zswarm.benches.bench_plain import BLOCK, RUN_ID, Inbox
from zswarm.protocol.faults import percentile
from zswarm.protocol.keys import Keys


def robot(rid: int, neighbours: list[int], endpoint: str, warm: int) -> None:
    from zswarm.protocol.session import client_config
    keys = Keys(RUN_ID)
    states = Inbox()
    lock = threading.Lock()
    held: dict[int, tuple[int, float, float]] = {}          # j -> (stamp ns, x, y)
    ages: dict[int, list[float]] = {j: [] for j in neighbours}
    transits: dict[int, list[float]] = {j: [] for j in neighbours}
    latest: list[Any] = []

    def on_state(sample: zenoh.Sample) -> None:
        body = msgpack.unpackb(sample.payload.to_bytes())
        latest[:] = [body]
        states.put(0, body[0])

    def on_pose(sample: zenoh.Sample) -> None:
        now = time.time_ns()
        k, j, stamp, x, y = msgpack.unpackb(sample.payload.to_bytes())
        with lock:
            held[j] = (stamp, x, y)
            if k >= warm:
                transits[j].append((now - stamp) / 1e6)

    with zenoh.open(client_config([endpoint])) as session:
        subs = [session.declare_subscriber(keys.state(rid), on_state)]
        subs += [session.declare_subscriber(keys.pose(j), on_pose) for j in neighbours]
        pub_pose = session.declare_publisher(keys.pose(rid), congestion_control=BLOCK)
        pub_cmd = session.declare_publisher(keys.cmd(rid), congestion_control=BLOCK)
        pub_report = session.declare_publisher(keys.report(rid), congestion_control=BLOCK)
        token = session.liveliness().declare_token(keys.alive_robot(rid))
        cpu0, seen = 0.0, -1
        while True:
            states.wait_all([0], seen + 1, timeout_s=60.0)
            st = latest[0]
            k, final = st[0], st[-1]
            seen = k
            if final:
                break
            if k >= warm and not cpu0:
                cpu0 = time.process_time()
            now = time.time_ns()
            pub_pose.put(msgpack.packb([k, rid, now, st[2], st[3]]))
            fx = fy = 0.0
            with lock:
                for j, (stamp, x, y) in held.items():
                    fx += 0.1 * (x - st[2])
                    fy += 0.1 * (y - st[3])
                    if k >= warm:
                        ages[j].append((now - stamp) / 1e6)
            pub_cmd.put(msgpack.packb([k, rid, fx, fy]))
        links = {j: [percentile(ages[j], 50), percentile(ages[j], 99),
                     percentile(transits[j], 50), percentile(transits[j], 99)] for j in neighbours}
        pub_report.put(msgpack.packb([rid, time.process_time() - cpu0, list(links.values())]))
        time.sleep(0.5)          # let the report out before the session closes
        token.undeclare()
        for s in subs:
            s.undeclare()


def world(scenario: str, dt_s: float, seconds: float, warm: int) -> dict[str, Any]:
    from zswarm.protocol import formation
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.session import free_tcp_endpoint, hub_config
    sc = scn.load(scenario)
    ids = scn.robot_ids(sc)
    keys = Keys(RUN_ID)
    endpoint = free_tcp_endpoint()
    cmds, reports, ready = Inbox(), Inbox(), Inbox()
    ticks = warm + int(round(seconds / dt_s))

    def on_cmd(sample: zenoh.Sample) -> None:
        body = msgpack.unpackb(sample.payload.to_bytes())
        cmds.put(body[1], body[0])

    def on_report(sample: zenoh.Sample) -> None:
        rid, cpu_s, links = msgpack.unpackb(sample.payload.to_bytes())
        reports.put(rid, 0, (cpu_s, links))

    def on_alive(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            ready.put(keys.robot_id_of(str(sample.key_expr)), 0)

    env = dict(os.environ, PYTHONPATH=IMPORT_ROOT, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    procs = []
    with zenoh.open(hub_config([endpoint])) as session:
        subs = [session.declare_subscriber(keys.cmd_all, on_cmd),
                session.declare_subscriber(keys.report_all, on_report),
                session.liveliness().declare_subscriber(keys.alive_robot_all, on_alive, history=True)]
        pubs = {rid: session.declare_publisher(keys.state(rid), congestion_control=BLOCK) for rid in ids}
        try:
            for rid in ids:
                nb = sorted(formation.neighbours(sc, rid))
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "zswarm.benches.bench_plain_realtime", "--robot", str(rid),
                     "--neighbours", ",".join(map(str, nb)), "--connect", endpoint,
                     "--warm", str(warm)], env=env))
            ready.wait_all(ids, 0, timeout_s=120.0)
            start = {rid: (float(r["start_m"][0]), float(r["start_m"][1])) for rid, r in
                     zip(ids, sc["robots"], strict=True)}
            late = overruns = 0
            cpu0 = t_start = 0.0
            t0 = time.monotonic()
            for k in range(ticks + 1):
                due = t0 + k * dt_s
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                elif -wait > dt_s:
                    overruns += k > warm
                if k > warm:              # the previous tick's commands: in by now, or late
                    with cmds.cond:
                        late += sum(1 for rid in ids if cmds.got.get(rid, -2) < k - 1)
                if k == warm:
                    cpu0, t_start = time.process_time(), time.monotonic()
                final = k == ticks
                for rid in ids:
                    pubs[rid].put(msgpack.packb([k, rid, *start[rid], k * dt_s, final]))
            wall_s = time.monotonic() - t_start
            world_cpu = time.process_time() - cpu0
            reports.wait_all(ids, 0)
        finally:
            for p in procs:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
            for s in subs:
                s.undeclare()
    got = list(reports.extra.values())
    links = [row for _, rows in got for row in rows if row[0] is not None]
    measured = ticks - warm
    return {"n": len(ids), "dt_s": dt_s, "ticks": measured,
            "pose_age_ms_p50": statistics.median(r[0] for r in links) if links else None,
            "pose_age_ms_p99": max(r[1] for r in links) if links else None,
            "transit_ms_p50": statistics.median(r[2] for r in links if r[2] is not None) if links else None,
            "transit_ms_p99": max(r[3] for r in links if r[3] is not None) if links else None,
            "late_command_share": late / (len(ids) * measured) if measured else 0.0,
            "tick_overruns": overruns,
            "cpu_cores": (world_cpu + sum(cpu for cpu, _ in got)) / wall_s if wall_s else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="zswarm.benches.bench_plain_realtime",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?")
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--warm", type=int, default=20)
    ap.add_argument("--robot", type=int)
    ap.add_argument("--neighbours", default="")
    ap.add_argument("--connect")
    args = ap.parse_args(argv)
    if args.robot is not None:
        robot(args.robot, [int(j) for j in args.neighbours.split(",") if j], args.connect, args.warm)
        return 0
    print(json.dumps(world(args.scenario, args.dt, args.seconds, args.warm)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
