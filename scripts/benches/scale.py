"""`zswarm bench --scale [--quick] [--json FILE]`: the scale table. A realtime zswarm run
of N robots at a wall rate beside the plain loop of the same message pattern on the same
clock (zswarm.benches.bench_plain_realtime), for N = 10, 30, 100 at 10, 20 and 50 Hz; per
cell the pose age p99 (the oldest pose a robot used, over every watched link) and the
share of late commands, each side's, and the ratio of the ages. The two sides of a cell
run one after the other, their order swapped from cell to cell (the host's speed
drifts). A cell lasts ``SECONDS_AT`` of simulated (= wall) time, 200 ticks at every
rate, so one burst of the host does not decide a cell. ``--quick``: N = 10
at 10 and 50 Hz, 2 s each (a smoke run: its figures say little)."""
from __future__ import annotations

from zswarm.benches.bench import plain_realtime, realtime_row, run, scenario_for

NS = (10, 30, 100)
HZ = (10, 20, 50)
SECONDS_AT = {10: 20.0, 20: 10.0, 50: 4.0}


def cell(n: int, hz: int, seconds: float, plain_first: bool) -> dict:
    """One cell of the table: zswarm's figures and the plain loop's, made side by side."""
    dt_s = 1.0 / hz
    got: dict = {}
    for side in (("plain", "ours") if plain_first else ("ours", "plain")):
        if side == "plain":
            got["plain"] = plain_realtime(n, dt_s, seconds)
        else:
            got["ours"] = realtime_row(run(scenario_for(n), ['clock="realtime"', f"dt_s={dt_s}",
                                                             f"max_time_s={seconds}"], replay=True))
    ours, plain = got["ours"], got["plain"]
    age, plain_age = ours["pose_age_ms_p99"], plain["pose_age_ms_p99"]
    return {"pose_age_ms_p99": age, "plain_pose_age_ms_p99": plain_age,
            "age_over_plain": age / plain_age if age is not None and plain_age else None,
            "late_command_share": ours["late_command_share"],
            "plain_late_command_share": plain["late_command_share"],
            "tick_overruns": ours["tick_overruns"], "seconds": seconds}


def measure(quick: bool) -> dict:
    cells = [(10, 10), (10, 50)] if quick else [(n, hz) for n in NS for hz in HZ]
    table: dict = {}
    for i, (n, hz) in enumerate(cells):
        seconds = 2.0 if quick else SECONDS_AT[hz]
        table[f"{n}@{hz}"] = cell(n, hz, seconds, plain_first=i % 2 == 1)
    return {"scale": table, "quick": quick}


def _num(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def print_table(fig: dict) -> None:
    print(f"{'N @ Hz':>9s} {'age p99 ms':>11s} {'plain':>8s} {'ratio':>6s} "
          f"{'late':>8s} {'plain late':>11s} {'overruns':>9s}")
    for name, c in fig["scale"].items():
        n, hz = name.split("@")
        print(f"{n + ' @ ' + hz:>9s} {_num(c['pose_age_ms_p99'], '.1f'):>11s} "
              f"{_num(c['plain_pose_age_ms_p99'], '.1f'):>8s} {_num(c['age_over_plain'], '.2f'):>6s} "
              f"{_num(100 * c['late_command_share'], '.2f') + ' %':>8s} "
              f"{_num(100 * c['plain_late_command_share'], '.2f') + ' %':>11s} {c['tick_overruns']:>9d}")


def main(quick: bool, json_path: str | None) -> int:
    fig = measure(quick)
    print_table(fig)
    if json_path:
        from zswarm.world.record import write_json_atomic
        write_json_atomic(json_path, fig)
    return 0
