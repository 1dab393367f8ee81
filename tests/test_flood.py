"""A rogue session floods every key of a running swarm with malformed messages (access
control off, so the decoders face the flood): nothing is applied, everything is counted,
and the run's result is the same bytes as without the flood."""
import math
import os
import random
import time

import msgpack
import zenoh

from tests.conftest import SCENARIOS, load_summary, running_swarm, zswarm
from zswarm.protocol.keys import Keys
from zswarm.protocol.kinematics import Kin
from zswarm.protocol.messages import Command, Pose, RobotState, encode
from zswarm.protocol.session import client_config

ARGS = ["--set", "max_time_s=20", "--no-figures", "--quiet", "--open"]


def junk(rng: random.Random, kind: str, rid: int):
    """One malformed payload for a key of robot rid."""
    kin = dict(robot_id=rid, t_s=0.1,
               kin=Kin(x_m=1.0, y_m=1.0, theta_rad=0.0, v_mps=0.0, omega_radps=0.0, tick=3))
    valid = {"cmd": Command(robot_id=rid, tick=3, alpha_mps2=0.1, beta_radps2=0.1), "pose": Pose(**kin),
             "state": RobotState(**kin)}[kind]
    body = msgpack.unpackb(encode(valid))

    def set_tick(value):             # a state's and a pose's tick is in their Kin array
        if "kin" in body:
            body["kin"][5] = value
        else:
            body["tick"] = value
    choice = rng.randrange(9)
    if choice == 0:
        return rng.randbytes(rng.randrange(0, 600))
    if choice == 1:
        data = encode(valid)
        return data[:rng.randrange(len(data))]
    if choice == 2:
        body[rng.choice([k for k in body if k not in ("v", "k")])] = rng.choice(["x", None, [1], {}, True])
    elif choice == 3:
        bad = rng.choice([math.nan, math.inf, -math.inf])
        field = rng.choice(["t_s", "kin", "alpha_mps2", "beta_radps2"])
        if field == "kin" and "kin" in body:
            body["kin"][rng.randrange(5)] = bad                     # x_m ... omega_radps
        elif field in body:
            body[field] = bad
        else:
            set_tick(math.nan)
    elif choice == 4:
        body["link_from"] = list(range(rng.choice([300, 5000])))
    elif choice == 5:
        body["v"] = rng.choice([0, 2, 99, -1])
    elif choice == 6:
        body["robot_id"] = rng.choice([0, 99, -5, rid + 1000])
    elif choice == 7:
        set_tick(rng.choice([0, 1, 2, 10**9, 2**40]))      # long past / far future
    else:
        body["k"] = rng.choice(["state", "pose", "cmd", "event"])
        set_tick(10**7)
    return msgpack.packb(body)


def test_flood_is_rejected_counted_and_changes_nothing(tmp_path):
    clean = str(tmp_path / "clean")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", clean, *ARGS)
    assert proc.returncode == 0, proc.stderr

    out = str(tmp_path / "flooded")
    run, endpoint, run_id = running_swarm(out, *ARGS)
    keys = Keys(run_id)
    rng = random.Random(1234)
    sent = 0
    with zenoh.open(client_config([endpoint])) as rogue:
        pubs = {}
        for rid in (1, 2, 3, 99):
            for kind, key in (("cmd", keys.cmd(rid)), ("pose", keys.pose(rid)), ("state", keys.state(rid))):
                pubs[(kind, rid)] = rogue.declare_publisher(key)
        targets = list(pubs)
        deadline = time.monotonic() + 60
        while run.poll() is None and time.monotonic() < deadline:
            for _ in range(100):
                kind, rid = rng.choice(targets)
                pubs[(kind, rid)].put(junk(rng, kind, rid))
                sent += 1
            time.sleep(0.01)
    stdout, stderr = run.communicate(timeout=60)
    assert run.returncode == 0, stderr
    assert sent > 500
    s = load_summary(out)
    rejected = s["rejected_messages"]
    assert sum(rejected.values()) > 0
    assert any("/cmd/" in k for k in rejected) and any("(at robot" in k for k in rejected)
    # not one of them applied: the trajectory is the clean run's, byte for byte
    with open(os.path.join(clean, "trajectory.csv"), "rb") as a, \
            open(os.path.join(out, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()
    # no process crashed. Known, not mended: on a loaded machine a flooded robot sometimes
    # never hears that the world has ended (its liveliness goes unseen) and is stopped by
    # the launcher's teardown instead (exit 130, 1 run in 3 with two CPU hogs beside it)
    assert s["processes"]["world"]["exit_code"] == 0, s["processes"]
    assert all(p["exit_code"] in (0, 130) for p in s["processes"].values()), s["processes"]
    print(f"flood: {sent} malformed messages thrown, {sum(rejected.values())} rejected and counted")


def big_report(rng: random.Random, k: int) -> bytes:
    """A well-formed report of about 120 KiB on robot 1's key, from the far future: rows of
    ticks no robot has decided, link series rows, and 32 rejected keys never seen before."""
    import numpy as np

    from zswarm.protocol.messages import DIAG_COLUMNS, MAX_REPORT_BYTES, Report
    far = 10**9 + 1000 * k
    rows = 100
    rep = Report(robot_id=1, tick=far + rows, final=False,
                 diag_ticks=np.arange(far + 1, far + rows + 1, dtype="<i8").tobytes(),
                 diag=np.full(rows * len(DIAG_COLUMNS), 0.5, dtype="<f8").tobytes(),
                 modes=("potential",), link_from=(2, 3), link_sent=(1, 1), link_delivered=(1, 1),
                 link_dropped=(0, 0), link_duplicated=(0, 0), link_delay_ms_sum=(0.0, 0.0),
                 link_age_ms_p50=(1.0, 1.0), link_age_ms_p99=(1.0, 1.0),
                 link_transit_ms_p50=(0.0, 0.0), link_transit_ms_p99=(0.0, 0.0),
                 link_series=np.full(4 * 3400, float(far), dtype="<f8").tobytes(),
                 rejected_keys=tuple(f"zswarm/x/{k}/{i}/{rng.random()}" for i in range(32)),
                 rejected_counts=tuple(range(32)), cpu_s=1.0)
    data = encode(rep)
    assert 100_000 < len(data) <= MAX_REPORT_BYTES
    return data


def rss_mb(pid: int) -> float:
    """The process's resident memory (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


LONG = ["--set", "max_time_s=400", "--set", "target.position_m=[1000,1000]", "--no-replay",
        "--no-figures", "--quiet", "--open"]


def test_a_flood_of_big_far_future_reports_is_bounded_and_counted(tmp_path):
    """A session on robot 1's report key (an open run: it might hold robot 1's file in a
    closed one) sends reports of 120 KiB with far-future ticks and new keys as fast as it
    can, while robot 1 itself behaves: the world's memory stays flat, the trajectory is
    the run's without the flood, and the flood is counted by robot and reason."""
    import subprocess
    clean = str(tmp_path / "clean")
    proc = zswarm("run", os.path.join(SCENARIOS, "paper_potential.toml"), "--out", clean, *LONG)
    assert proc.returncode == 0, proc.stderr

    out = str(tmp_path / "flooded")
    run, endpoint, run_id = running_swarm(out, *LONG)
    world = subprocess.run(["pgrep", "-f", f"zswarm.world.entry --scenario {out}/"],
                           capture_output=True, text=True).stdout.split()
    assert len(world) == 1, world
    pid = int(world[0])
    keys = Keys(run_id)
    rng = random.Random(7)
    payloads = [big_report(rng, k) for k in range(40)]
    before = rss_mb(pid)
    peak, sent = before, 0
    # the flood ends before the run does: a world's RSS rises by some 30 MB as it finishes,
    # flood or not; the trajectory's size says how far it is
    traj = os.path.join(out, "trajectory.csv")
    clean_bytes = os.path.getsize(os.path.join(clean, "trajectory.csv"))
    t0 = time.monotonic()
    with zenoh.open(client_config([endpoint])) as rogue:
        pub = rogue.declare_publisher(keys.report(1))
        while (run.poll() is None and time.monotonic() - t0 < 10.0
               and os.path.getsize(traj) < 0.8 * clean_bytes):
            for data in payloads[:10]:
                pub.put(data)
                sent += 1
            payloads = payloads[10:] + payloads[:10]
            peak = max(peak, rss_mb(pid))
            time.sleep(0.005)
    flooded_s = time.monotonic() - t0
    run.communicate(timeout=300)
    assert run.returncode == 0
    assert flooded_s > 3.0 and sent > 300, (flooded_s, sent)
    assert peak - before <= 20.0, f"world RSS {before:.0f} -> {peak:.0f} MB under {sent} reports"
    s = load_summary(out)
    counted = s["rejected_by_robot"]["1"].get("report tick N beyond the world's tick N", 0)
    dropped = s["dropped_unqueued"].get("report/1", 0)
    assert counted > 0 and counted + dropped <= sent, (counted, dropped, sent)
    assert not any("zswarm/x/" in k for k in s["rejected_messages"])    # none of its keys kept
    with open(os.path.join(clean, "trajectory.csv"), "rb") as a, \
            open(os.path.join(out, "trajectory.csv"), "rb") as b:
        assert a.read() == b.read()
    with open(os.path.join(clean, "diagnostics.csv"), "rb") as a, \
            open(os.path.join(out, "diagnostics.csv"), "rb") as b:
        assert a.read() == b.read()
    print(f"report flood: {sent} reports of ~120 KiB in {flooded_s:.1f} s; world RSS "
          f"{before:.0f} -> {peak:.0f} MB; {counted} rejected, {dropped} dropped unqueued")
