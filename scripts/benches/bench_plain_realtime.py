"""The realtime baseline: the plain loop's message pattern (zswarm.benches.bench_plain) on a
wall clock, as a zswarm realtime run does it.

The world puts ``state/i`` to each of N robot processes every ``dt`` seconds of wall time
and waits for nothing (but tick 0, the start-up round: it waits for every first command
before its wall clock starts, as a zswarm realtime run does); a robot answers each state
at once with the poses it holds (its formation neighbours'), puts ``pose/i`` (stamped with
the wall time in ns) and ``cmd/i``. What it measures, with the fields of zswarm's
``realtime`` summary as ``zswarm bench`` pools them: the age of each held pose when a
robot decides (now - its stamp) and its transit (arrival - stamp), per link p50 and p99,
pooled as the median of the p50s and the largest p99; ``late_command_share``, the
robot-ticks whose command had not come when the next tick began; ``tick_overruns``, the
ticks the world began later than one period after their time; and ``cpu_cores``, the CPU
of every process over the wall time measured.

    python -m zswarm.benches.bench_plain_realtime SCENARIO --dt 0.1 --seconds 10 [--warm W]

prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import threading
import time
from typing import Any

import msgpack
import zenoh

from zswarm.benches.bench_plain import Hub, Inbox, RobotLinks, neighbours_of, robot_arguments
from zswarm.protocol.percentiles import percentile


def robot(rid: int, neighbours: list[int], endpoint: str, warm: int) -> None:
    from zswarm.protocol.session import client_config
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
        links_out = RobotLinks.open(session, rid, neighbours, on_state, on_pose)
        pub_pose, pub_cmd = links_out.pose, links_out.cmd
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
        links_out.close(msgpack.packb([rid, time.process_time() - cpu0, list(links.values())]))


def world(scenario: str, dt_s: float, seconds: float, warm: int) -> dict[str, Any]:
    ticks = warm + int(round(seconds / dt_s))
    with Hub(scenario, "zswarm.benches.bench_plain_realtime", ["--warm", str(warm)]) as hub:
        ids, pubs, cmds = hub.ids, hub.pubs, hub.cmds
        start = {rid: (float(r["start_m"][0]), float(r["start_m"][1])) for rid, r in
                 zip(ids, hub.sc["robots"], strict=True)}
        late = overruns = 0
        cpu0 = t_start = 0.0
        t0 = time.monotonic()
        for k in range(ticks + 1):
            wait = t0 + k * dt_s - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            elif -wait > dt_s:
                overruns += k > warm
            if k > warm:                  # the previous tick's commands: in by now, or late
                with cmds.cond:
                    late += sum(1 for rid in ids if cmds.got.get(rid, -2) < k - 1)
            if k == warm:
                cpu0, t_start = time.process_time(), time.monotonic()
            final = k == ticks
            for rid in ids:
                pubs[rid].put(msgpack.packb([k, rid, *start[rid], k * dt_s, final]))
            if k == 0:                    # the start-up round, as a zswarm realtime run's
                cmds.wait_all(ids, 0, timeout_s=60.0)
                t0 = time.monotonic() - dt_s
        wall_s = time.monotonic() - t_start
        world_cpu = time.process_time() - cpu0
        hub.reports.wait_all(ids, 0)
        got = list(hub.reports.extra.values())      # [cpu s, link rows] each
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
    robot_arguments(ap)
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args(argv)
    if args.robot is not None:
        robot(args.robot, neighbours_of(args), args.connect, args.warm)
        return 0
    print(json.dumps(world(args.scenario, args.dt, args.seconds, args.warm)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
