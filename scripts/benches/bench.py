"""`zswarm bench [--quick] [--json FILE]`: what the framework costs, each speed figure
beside a baseline measured in the same run (these machines are shared and noisy).

Figures: transport_rtt_us (Zenoh ping-pong between two processes, the world's and the
robots' session settings), udp_rtt_us (raw UDP ping-pong on loopback), lockstep_ticks_per_s
(paper scenario, full law, fault layer and recording on), lockstep_overhead_ratio (= 1e6 /
(ticks/s x rtt)), centralized_ticks_per_s (same cores in one process) and its ratio,
lockstep_tick_ms_by_n and lockstep_growth_exponent, realtime_by_n at 50 Hz (pose age,
transport transit, late commands, CPU cores used, PSS per robot process), max_n_at_50hz
beside plain_realtime_by_n and plain_max_n_at_50hz (the plain loop on the same 50 Hz clock,
N = 10 and 30: what the host carries at all), and ready_s_n100; beside each lockstep figure
the plain loop of the same message pattern (zswarm.benches.bench_plain): plain_tick_ms_by_n,
tick_over_plain_by_n, cpu_ms_per_robot_tick_by_n (every process of the swarm, world and
recorder included, over N x ticks, from the run's own summary) and
plain_cpu_ms_per_robot_tick_by_n; both sides in the steady state, after 20 ticks (the plain
loop's warm-up; the run's summary ``steady`` from the end of its first report flush,
runtime.flush_every_ticks = 20 here). Full runs only: realtime_10hz_n100 (N = 100 at dt =
0.1 s) beside plain_realtime_10hz_n100 (the plain loop on the same wall clock,
zswarm.benches.bench_plain_realtime; their pose-age p99 ratio rt10_pose_age_p99_over_plain)
and soak_n30 (20,000 ticks of swarm_30 with loss and delay: memory growth of the world and
the recorder fitted from tick 8,000 on, the RSS series fitted, replay bytes per
robot-tick). ``--trace`` prints where a tick goes (runtime.trace timestamps).
"""
from __future__ import annotations

import json
import math
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from zswarm import IMPORT_ROOT
from zswarm.scenarios import HERE as SCEN  # shipped in the wheel: no repository needed
from zswarm.world import procstat

HERE = IMPORT_ROOT


def _spawn_peer(*args) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=HERE)
    return subprocess.Popen([sys.executable, "-m", "zswarm.benches.bench_peer", *map(str, args)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def transport_rtt_us(count: int) -> float:
    import zenoh

    from zswarm.protocol.session import free_tcp_endpoint, hub_config
    ep = free_tcp_endpoint()
    ping, pong = "zswarm/bench/ping", "zswarm/bench/pong"
    warm = 200
    with zenoh.open(hub_config([ep])) as session:
        ready = threading.Event()
        live = session.liveliness().declare_subscriber(pong + "/ready", lambda s: ready.set(), history=True)
        sub = session.declare_subscriber(pong, zenoh.handlers.FifoChannel(1024))
        pub = session.declare_publisher(ping, congestion_control=zenoh.CongestionControl.BLOCK)
        peer = _spawn_peer("zenoh", ep, ping, pong, count + warm)
        if not ready.wait(30):
            peer.kill()
            raise RuntimeError("the Zenoh ping-pong peer never came up")
        rtts = []
        payload = bytes(64)
        for k in range(count + warm):
            t0 = time.perf_counter_ns()
            pub.put(payload)
            sub.recv()
            if k >= warm:
                rtts.append((time.perf_counter_ns() - t0) / 1000.0)
        peer.wait(10)
        live.undeclare()
        sub.undeclare()
    return statistics.median(rtts)


def udp_rtt_us(count: int) -> float:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    warm = 200
    peer = _spawn_peer("udp", port, count + warm)
    rtts = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(0.2)
        payload = bytes(64)
        k = 0
        while k < count + warm:
            t0 = time.perf_counter_ns()
            sock.sendto(payload, ("127.0.0.1", port))
            try:
                sock.recvfrom(2048)
            except TimeoutError:          # the peer was not bound yet
                continue
            if k >= warm:
                rtts.append((time.perf_counter_ns() - t0) / 1000.0)
            k += 1
    peer.wait(10)
    return statistics.median(rtts)


def _sample(pid: int, pss: dict, cpu: dict, cmd: dict, with_pss: bool = True) -> None:
    """CPU time (cheap) and, when asked, PSS: smaps_rollup walks the page tables, a cost
    the benchmark must not put on the run it measures too often."""
    try:
        if with_pss:
            with open(f"/proc/{pid}/smaps_rollup") as fh:
                for line in fh:
                    if line.startswith("Pss:"):
                        pss[pid] = max(pss.get(pid, 0.0), int(line.split()[1]) / 1024.0)
        cpu_now = procstat.cpu_s(pid)        # 0.0 once it is gone: its last reading stays
        if cpu_now:
            cpu[pid] = cpu_now
        if not cmd.get(pid, "").startswith("zswarm "):     # until it has set its title
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd[pid] = fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        pass


def run(scenario: str, overrides: list[str], *, replay=True, timeout_s=900, keep=False,
        extra: tuple[str, ...] = ()) -> dict:
    """One `zswarm run` (``extra``: more of its arguments), sampling its processes' PSS
    and CPU time while it runs."""
    out = tempfile.mkdtemp(prefix="zswarm-bench-")
    cmd = [sys.executable, "-m", "zswarm.cli", "run", scenario, "--out", out, "--overwrite",
           "--no-figures", "--quiet", *extra] + [a for o in overrides for a in ("--set", o)]
    if not replay:
        cmd.append("--no-replay")
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=HERE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready_s = [None]

    def read_err():
        for line in proc.stderr:
            if "processes ready" in line and ready_s[0] is None:
                ready_s[0] = time.monotonic() - t0
    reader = threading.Thread(target=read_err, daemon=True)
    reader.start()
    pss, cpu, cmds = {}, {}, {}
    direct: set[int] = set()
    rounds = 0
    while proc.poll() is None:
        direct.update(procstat.children(proc.pid))
        if time.monotonic() - t0 > timeout_s:
            proc.terminate()
        for pid in procstat.descendants(proc.pid):
            _sample(pid, pss, cpu, cmds, with_pss=rounds % 4 == 0 or pid not in pss)   # ~1 s
        rounds += 1
        time.sleep(0.25)
    reader.join(5)
    if not os.path.exists(os.path.join(out, "summary.json")):
        raise RuntimeError(f"bench run of {os.path.basename(scenario)} left no summary "
                           f"(exit {proc.returncode}): {out}")
    with open(os.path.join(out, "summary.json"), encoding="utf-8") as fh:
        summary = json.load(fh)
    rrd = os.path.join(out, "replay.rrd")
    replay_bytes = os.path.getsize(rrd) if os.path.exists(rrd) else 0
    if not keep:
        shutil.rmtree(out, ignore_errors=True)
    # robots are the fork server's children; their title names them
    agents = [p for p, c in cmds.items() if p not in direct and c.startswith("zswarm robot ")]
    summary["_bench"] = {"ready_s": ready_s[0], "total_s": time.monotonic() - t0,
                         "cpu_s": sum(cpu.values()), "replay_bytes": replay_bytes,
                         "ros2_cpu_s": sum(v for p, v in cpu.items()
                                           if cmds.get(p, "").startswith("zswarm ros2 bridge")),
                         "pss_mb_per_robot": statistics.mean(pss[p] for p in agents if p in pss)
                         if any(p in pss for p in agents) else None}
    return summary


def plain(n: int, ticks: int) -> dict:
    """The plain loop of the same message pattern (zswarm.benches.bench_plain), in this run."""
    env = dict(os.environ, PYTHONPATH=HERE)
    proc = subprocess.run([sys.executable, "-m", "zswarm.benches.bench_plain", scenario_for(n),
                           "--ticks", str(ticks)], cwd=HERE, env=env, capture_output=True,
                          text=True, timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(f"plain loop N={n} failed: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


PLAIN_WARM_TICKS = 20          # zswarm.benches.bench_plain's --warm default


def scenario_for(n: int) -> str:
    return os.path.join(SCEN, "paper_potential.toml" if n == 3 else f"swarm_{n}.toml")


def plain_realtime(n: int, dt_s: float, seconds: float) -> dict:
    """The plain loop on a wall clock (zswarm.benches.bench_plain_realtime), in this run, with
    its robots' PSS sampled as ``run`` samples a swarm's; every tick from the first counts,
    as a zswarm run's realtime summary counts them (no warm-up left out)."""
    env = dict(os.environ, PYTHONPATH=HERE)
    proc = subprocess.Popen([sys.executable, "-m", "zswarm.benches.bench_plain_realtime", scenario_for(n),
                             "--dt", str(dt_s), "--seconds", str(seconds), "--warm", "0"], cwd=HERE, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pss: dict = {}
    rounds = 0
    while proc.poll() is None:
        for pid in procstat.children(proc.pid):
            _sample(pid, pss, {}, {}, with_pss=rounds % 4 == 0 or pid not in pss)
        rounds += 1
        time.sleep(0.25)
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"plain realtime loop N={n} failed: {err.strip().splitlines()[-1:]}")
    fig = json.loads(out.strip().splitlines()[-1])
    fig["pss_mb_per_robot"] = statistics.mean(pss.values()) if pss else None
    return fig


def pooled(summary: dict, key: str, how) -> float | None:
    vals = [link[key] for link in summary.get("links", {}).values() if link.get(key) is not None]
    return how(vals) if vals else None


def realtime_row(s: dict) -> dict:
    b = s["_bench"]
    return {"pose_age_ms_p50": pooled(s, "age_ms_p50", statistics.median),
            "pose_age_ms_p99": pooled(s, "age_ms_p99", max),
            "transit_ms_p50": pooled(s, "transit_ms_p50", statistics.median),
            "transit_ms_p99": pooled(s, "transit_ms_p99", max),
            "late_command_share": s["realtime"]["late_command_share"],
            "tick_overruns": s["realtime"]["tick_overruns"],
            "cpu_cores": b["cpu_s"] / s["wall_time_s"],
            "pss_mb_per_robot": b["pss_mb_per_robot"]}


def holds_50hz(rows: dict) -> int:
    """The largest N whose 50 Hz row holds: < 0.1 % late, no overrun, transit p99 <= 10 ms."""
    holds = [int(n) for n, r in rows.items() if r["late_command_share"] < 0.001 and r["tick_overruns"] == 0
             and r["transit_ms_p99"] is not None and r["transit_ms_p99"] <= 10.0]
    return max(holds) if holds else 0


SOAK_TICKS = 20000
SOAK_STEADY_FROM = 8000


def soak(ticks: int) -> dict:
    """A long swarm_30 lockstep run with loss and delay: growth of the world's and the
    recorder's memory and the replay's size."""
    s = run(scenario_for(30), [f"max_time_s={ticks * 0.05}", "target.position_m=[1000,1000]",
                               "network.loss=0.1", "network.delay_ms=50"], replay=True)
    m = s["memory"]

    def growth(series):
        """Least-squares slope per 1000 ticks of the RSS peaks of each memory window
        (zswarm.world.meter) in the steady state: from tick SOAK_STEADY_FROM on. The
        recorder's first writes and the allocators' first growth are behind by then: a
        4,000-tick soak read its start-up (+4.3 MB per 1,000 ticks against +0.36 after
        tick 5,000 of a 20,000-tick run), and with the recorder's 2,000-tick cycle its
        peaks read 201, 255, 239, 258, 265, 258, 259, 259 MB at ticks 2,000-16,000: a
        plateau from tick 8,000 that a fit from 4,000 read as +0.9 MB per 1,000 ticks."""
        pts = [(t, v) for t, v in zip(m["ticks"], series, strict=False) if t >= SOAK_STEADY_FROM]
        if len(pts) < 2:
            return None
        mt = statistics.mean(t for t, _ in pts)
        mv = statistics.mean(v for _, v in pts)
        return 1000.0 * (sum((t - mt) * (v - mv) for t, v in pts) / sum((t - mt) ** 2 for t, _ in pts))
    return {"ticks": s["ticks"], "world_rss_growth_mb_per_1000_ticks": growth(m["world_rss_mb"]),
            "recorder_rss_growth_mb_per_1000_ticks": growth(m["recorder_rss_mb"]),
            "world_rss_mb": m["world_rss_mb"][-1:], "recorder_rss_mb": m["recorder_rss_mb"][-1:],
            "replay_bytes_per_robot_tick": s["_bench"]["replay_bytes"] / (30 * s["ticks"]),
            # the windows' RSS peaks the slopes are fitted to (the JSON keeps them; not printed)
            "memory": {k: m[k] for k in ("ticks", "world_rss_mb", "recorder_rss_mb")}}


def trace(n: int = 10, ticks: int = 300) -> dict:
    """Where a lockstep tick goes: the run's own timestamps (runtime.trace)."""
    s = run(scenario_for(n), [f"max_time_s={ticks * 0.05}", "target.position_m=[1000,1000]",
                              "runtime.trace=true"], replay=True)
    return {"n": n, "tick_ms": 1000.0 * s["loop_wall_s"] / s["ticks"], "segments": s["trace"]}


def print_trace(t: dict) -> None:
    print(f"where a lockstep tick goes: N = {t['n']}, {t['tick_ms']:.2f} ms a tick (mean)")
    print(f"{'segment':22s} {'p50 ms':>8s} {'p99 ms':>8s}  what")
    for name, seg in t["segments"].items():
        p50, p99 = seg["p50_ms"], seg["p99_ms"]
        print(f"{name:22s} {'-' if p50 is None else f'{p50:.3f}':>8s} "
              f"{'-' if p99 is None else f'{p99:.3f}':>8s}  {seg['what']}")


# lockstep runs against the plain loop: ticks per run (steady from tick 20) and rounds, each
# round a zswarm run and a plain-loop run side by side; a ratio is the median of the rounds'
LOCKSTEP_TICKS = {3: 1000, 10: 600, 30: 200, 100: 60}
LOCKSTEP_ROUNDS = {3: 5, 10: 5, 30: 3, 100: 1}


def radio_cost(n: int, ticks: int) -> dict:
    """network.model = "radio" at N robots: the world's channel and ledger time per tick
    (timed in process, ``Ledger.sent``) beside the steady lockstep tick of the same
    scenario through real processes, measured in the same bench run."""
    from zswarm.centralized import InProcess
    from zswarm.protocol import scenario as scn
    sets = ['network.model="radio"', f"max_time_s={ticks * 0.05}", "target.position_m=[1000,1000]",
            f"runtime.flush_every_ticks={PLAIN_WARM_TICKS}"]
    ref = InProcess(scn.load(scenario_for(n), sets))
    ledger, spent = ref.world.ledger, [0.0]
    untimed = ledger.sent

    def timed(*args):
        t0 = time.perf_counter()
        untimed(*args)
        spent[0] += time.perf_counter() - t0
    ledger.sent = timed
    ref.run()
    channel_ms = 1000.0 * spent[0] / max(1, ref.world.tick)
    steady = run(scenario_for(n), sets, replay=False).get("steady") or {}
    tick_ms = steady.get("tick_ms")
    return {"channel_ms_per_tick": channel_ms, "lockstep_tick_ms": tick_ms,
            "share_of_tick": channel_ms / tick_ms if tick_ms else None}


def ros2_cost(n: int, ticks: int, rounds: int) -> dict:
    """``zswarm run --ros2`` at N robots: the steady lockstep tick with the bridge over the
    same run without it, in paired rounds of this bench run (without, with, alternating);
    and the bridge process's own CPU per tick (it runs beside the tick: on a machine with
    few cores it competes with the robots for them)."""
    from zswarm.protocol.session import free_tcp_endpoint
    sets = [f"max_time_s={ticks * 0.05}", "target.position_m=[1000,1000]",
            f"runtime.flush_every_ticks={PLAIN_WARM_TICKS}"]
    ratios, bridge_ms = [], []
    for _ in range(rounds):
        off = (run(scenario_for(n), sets, replay=False).get("steady") or {}).get("tick_ms")
        s = run(scenario_for(n), sets, replay=False,
                extra=("--ros2", "--ros-endpoint", free_tcp_endpoint()))
        on = (s.get("steady") or {}).get("tick_ms")
        if off and on:
            ratios.append(on / off)
        bridge_ms.append(1000.0 * s["_bench"]["ros2_cpu_s"] / max(1, s["ticks"]))
    return {"tick_with_over_without": statistics.median(ratios) if ratios else None,
            "rounds": ratios, "bridge_cpu_ms_per_tick": statistics.median(bridge_ms)}


def measure(quick: bool) -> dict:
    from zswarm import centralized
    from zswarm.protocol import scenario as scn
    fig: dict = {}
    fig["transport_rtt_us"] = transport_rtt_us(300 if quick else 3000)
    fig["udp_rtt_us"] = udp_rtt_us(300 if quick else 3000)
    paper = os.path.join(SCEN, "paper_potential.toml")
    s = run(paper, [] if not quick else ["max_time_s=5"])
    fig["lockstep_ticks_per_s"] = s["ticks_per_wall_s"]
    fig["lockstep_overhead_ratio"] = 1e6 / (fig["lockstep_ticks_per_s"] * fig["transport_rtt_us"])
    sc = scn.load(paper, [] if not quick else ["max_time_s=5"])
    world, wall = centralized.run(sc)
    fig["centralized_ticks_per_s"] = world.tick / wall
    fig["centralized_over_lockstep"] = fig["centralized_ticks_per_s"] / fig["lockstep_ticks_per_s"]
    ns = (3, 10) if quick else (3, 10, 30, 100)
    ticks = LOCKSTEP_TICKS if not quick else {3: 40, 10: 40}
    rounds = LOCKSTEP_ROUNDS if not quick else {3: 2, 10: 2}
    by_n, plain_ms, cpu, plain_cpu = {}, {}, {}, {}
    tick_rounds, cpu_rounds = {}, {}
    for n in ns:
        ours, base = [], []
        for r in range(rounds[n]):
            # the two sides alternate (ours first, then the plain loop first): the host's
            # speed drifts, and each round's ratio compares runs made side by side
            for side in (("ours", "plain") if r % 2 == 0 else ("plain", "ours")):
                if side == "plain":
                    p = plain(n, ticks[n])
                    base.append((p["tick_ms"], p["cpu_ms_per_robot_tick"]))
                    continue
                # a far target: every run lasts its ticks (no arrival), like the plain loop's
                # measured from the end of the first report flush (tick 20), as the plain loop
                # leaves out its 20 warm-up ticks: start-up, imports and first solves behind
                s = run(scenario_for(n), [f"max_time_s={ticks[n] * 0.05}", "target.position_m=[1000,1000]",
                                          f"runtime.flush_every_ticks={PLAIN_WARM_TICKS}"], replay=True)
                steady = s.get("steady")
                if steady is None:
                    raise RuntimeError(f"bench run of N={n} has no steady-state window ({s['ticks']} ticks)")
                ours.append((steady["tick_ms"], steady["cpu_ms_per_robot_tick"]))
                if n == 100:
                    fig["ready_s_n100"] = s["_bench"]["ready_s"]
        key = str(n)
        by_n[key] = statistics.median(t for t, _ in ours)
        cpu[key] = statistics.median(c for _, c in ours)
        plain_ms[key] = statistics.median(t for t, _ in base)
        plain_cpu[key] = statistics.median(c for _, c in base)
        tick_rounds[key] = [a[0] / b[0] for a, b in zip(ours, base, strict=True)]
        cpu_rounds[key] = [a[1] / b[1] for a, b in zip(ours, base, strict=True)]
    fig["lockstep_tick_ms_by_n"] = by_n
    fig["plain_tick_ms_by_n"] = plain_ms
    fig["tick_over_plain_by_n"] = {n: statistics.median(v) for n, v in tick_rounds.items()}
    fig["tick_over_plain_rounds_by_n"] = tick_rounds
    fig["cpu_ms_per_robot_tick_by_n"] = cpu
    fig["plain_cpu_ms_per_robot_tick_by_n"] = plain_cpu
    fig["cpu_over_plain_by_n"] = {n: statistics.median(v) for n, v in cpu_rounds.items()}
    fig["cpu_over_plain_rounds_by_n"] = cpu_rounds
    big = [n for n in ns if n >= 10]
    if len(big) >= 2:
        xs = [math.log(n) for n in big]
        ys = [math.log(by_n[str(n)]) for n in big]
        mx, my = statistics.mean(xs), statistics.mean(ys)
        fig["lockstep_growth_exponent"] = (sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=False))
                                           / sum((x - mx) ** 2 for x in xs))
    else:
        fig["lockstep_growth_exponent"] = None
    rt = {}
    for n in ((10,) if quick else (10, 30, 100)):
        s = run(scenario_for(n), ['clock="realtime"', "dt_s=0.02", f"max_time_s={1.0 if quick else 4.0}"],
                replay=True)
        rt[str(n)] = realtime_row(s)
    fig.setdefault("ready_s_n100", None)
    fig["realtime_by_n"] = rt
    if not quick:
        s = run(scenario_for(100), ['clock="realtime"', "dt_s=0.1", "max_time_s=10.0"], replay=True)
        fig["realtime_10hz_n100"] = realtime_row(s)
        plain_rt = plain_realtime(100, 0.1, 10.0)
        fig["plain_realtime_10hz_n100"] = {k: plain_rt[k] for k in fig["realtime_10hz_n100"]}
        ages = fig["realtime_10hz_n100"]["pose_age_ms_p99"], plain_rt["pose_age_ms_p99"]
        fig["rt10_pose_age_p99_over_plain"] = ages[0] / ages[1] if None not in ages else None
        fig["soak_n30"] = soak(SOAK_TICKS)
    fig["max_n_at_50hz"] = holds_50hz(rt)
    # the plain loop on the same 50 Hz clock: how many robots this host's two hops carry
    # at all (a zswarm run cannot hold more than the plain loop of its messages)
    plain_rt50 = {str(n): plain_realtime(n, 0.02, 1.0 if quick else 4.0)
                  for n in ((10,) if quick else (10, 30))}
    fig["plain_realtime_by_n"] = {n: {k: r[k] for k in rt[n]} for n, r in plain_rt50.items()}
    fig["plain_max_n_at_50hz"] = holds_50hz(plain_rt50)
    if not quick:                        # two more swarm runs: the full bench's figure only
        fig["radio_by_n"] = {str(n): radio_cost(n, 200) for n in (10, 30)}
        fig["ros2_n30"] = ros2_cost(30, 300, 3)
    fig["quick"] = quick
    return fig


TARGETS = {"tick_over_plain": "<= 1.5 (N = 3), <= 1.3 (N >= 10)", "cpu_over_plain": "<= 1.2 (N >= 10)",
           "rt10_pose_age_ms_p99": "<= 110 (one tick + 10 ms)", "rt10_late_command_share": "< 0.001",
           "rt10_pose_age_p99_over_plain": "<= 1.3 (the plain loop's, same run)",
           "soak_world_rss_growth_mb_per_1000_ticks": "<= 1",
           "soak_recorder_rss_growth_mb_per_1000_ticks": "<= 1",
           "soak_replay_bytes_per_robot_tick": "<= 250",
           "lockstep_overhead_ratio": "<= 2.5 (plain prototype 2.6-3.4)",
           "lockstep_growth_exponent": "<= 1.1 (N = 10..100)",
           "max_n_at_50hz": ">= plain_max_n_at_50hz (p99 transit <= 10 ms, < 0.1 % late)",
           "ready_s_n100": "<= 5 s",
           "radio_share_of_tick": "<= 0.10 (N = 30)",
           "ros2_tick_with_over_without": "<= 1.05 (N = 30)"}


def _rounds(fig: dict, key: str, n: str) -> str:
    vals = fig.get(key, {}).get(n, [])
    return f"median of {len(vals)} rounds: " + ", ".join(f"{v:.2f}" for v in vals)


def print_table(fig: dict) -> None:
    rows = [("transport_rtt_us", fig["transport_rtt_us"], "baseline: Zenoh ping-pong"),
            ("udp_rtt_us", fig["udp_rtt_us"], "baseline: raw UDP ping-pong"),
            ("lockstep_ticks_per_s", fig["lockstep_ticks_per_s"], "paper scenario, 3 robots"),
            ("lockstep_overhead_ratio", fig["lockstep_overhead_ratio"], TARGETS["lockstep_overhead_ratio"]),
            ("centralized_ticks_per_s", fig["centralized_ticks_per_s"], "same maths, one process"),
            ("centralized_over_lockstep", fig["centralized_over_lockstep"], "prototype: ~45x")]
    for n, v in fig["lockstep_tick_ms_by_n"].items():
        rows.append((f"lockstep_tick_ms (N={n})", v, f"plain loop {fig['plain_tick_ms_by_n'][n]:.3f}"))
        rows.append((f"tick_over_plain (N={n})", fig["tick_over_plain_by_n"][n],
                     f"{TARGETS['tick_over_plain']}; {_rounds(fig, 'tick_over_plain_rounds_by_n', n)}"))
    for n, v in fig["cpu_ms_per_robot_tick_by_n"].items():
        rows.append((f"cpu_ms_per_robot_tick (N={n})", v,
                     f"plain loop {fig['plain_cpu_ms_per_robot_tick_by_n'][n]:.3f}"))
        rows.append((f"cpu_over_plain (N={n})", fig["cpu_over_plain_by_n"][n],
                     f"{TARGETS['cpu_over_plain']}; {_rounds(fig, 'cpu_over_plain_rounds_by_n', n)}"))
    rows.append(("lockstep_growth_exponent", fig["lockstep_growth_exponent"],
                 TARGETS["lockstep_growth_exponent"]))
    for n, r in fig["realtime_by_n"].items():
        for k, v in r.items():
            rows.append((f"realtime N={n} {k}", v, ""))
    for k, v in (fig.get("realtime_10hz_n100") or {}).items():
        rows.append((f"realtime 10 Hz N=100 {k}", v, TARGETS.get(f"rt10_{k}", "")))
    for k, v in (fig.get("plain_realtime_10hz_n100") or {}).items():
        rows.append((f"plain realtime 10 Hz N=100 {k}", v, "the plain loop, same run"))
    if fig.get("rt10_pose_age_p99_over_plain") is not None:
        rows.append(("rt10_pose_age_p99_over_plain", fig["rt10_pose_age_p99_over_plain"],
                     TARGETS["rt10_pose_age_p99_over_plain"]))
    for k, v in (fig.get("soak_n30") or {}).items():
        if k == "memory":
            continue
        rows.append((f"soak N=30 {k}", v[0] if isinstance(v, list) and v else v,
                     TARGETS.get(f"soak_{k}", "")))
    for n, r in fig.get("plain_realtime_by_n", {}).items():
        for k, v in r.items():
            rows.append((f"plain realtime N={n} {k}", v, "the plain loop, same run"))
    rows.append(("max_n_at_50hz", fig["max_n_at_50hz"], TARGETS["max_n_at_50hz"]))
    rows.append(("plain_max_n_at_50hz", fig.get("plain_max_n_at_50hz"), "the plain loop, same run"))
    rows.append(("ready_s_n100", fig["ready_s_n100"], TARGETS["ready_s_n100"]))
    for n, r in fig.get("radio_by_n", {}).items():
        rows.append((f"radio channel_ms_per_tick (N={n})", r["channel_ms_per_tick"],
                     f"lockstep tick {r['lockstep_tick_ms']:.3f} ms" if r["lockstep_tick_ms"] else ""))
        rows.append((f"radio share_of_tick (N={n})", r["share_of_tick"], TARGETS["radio_share_of_tick"]))
    r = fig.get("ros2_n30")
    if r:
        rows.append(("ros2 tick_with_over_without (N=30)", r["tick_with_over_without"],
                     f"{TARGETS['ros2_tick_with_over_without']}; rounds "
                     + ", ".join(f"{v:.3f}" for v in r["rounds"])))
        rows.append(("ros2 bridge_cpu_ms_per_tick (N=30)", r["bridge_cpu_ms_per_tick"],
                     "the bridge process, beside the tick"))
    print(f"{'figure':40s} {'value':>12s}  note")
    for name, v, note in rows:
        val = "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))
        print(f"{name:40s} {val:>12s}  {note}")


def main(quick: bool, json_path: str | None, *, trace: bool = False) -> int:
    if trace:
        print_trace(globals()["trace"]())
        return 0
    fig = measure(quick)
    print_table(fig)
    if json_path:
        from zswarm.world.record import write_json_atomic
        write_json_atomic(json_path, fig)
    return 0
