"""The embedded radio model (``network.model = "radio"``) against ns-3 at the same inputs.

    python -m zswarm.experiments.radio_vs_ns3 [--distance-ticks T] [--crowd-ticks T] [--json FILE]

Both channels alone (no swarm), driven as the world drives them: every tick each robot's
pose (``POSE_BYTES``, about a pose's encoded size: 106 to 114 bytes on wire version 2,
133 to 141 before) is offered at the robots' positions, then the channel is advanced to
the tick's end. Shadowing is off in both (ns-3 has no
log-normal shadowing); every other ``network.radio`` input is the default unless ``--set``.

- distance: two robots ``d`` m apart, both sending, 0 to 150 m every 5 m: the delivered
  share (target: within 0.05 of ns-3's at every distance);
- crowd: 10, 30 and 50 robots at fixed random places in a 20 m square, 6 and 1 Mbit/s:
  the delivered share of every (frame, receiver) and the median delay of the delivered
  (target: within 20 % of ns-3's), and each channel's wall milliseconds per tick.

Needs ns-3 (``pip install 'zswarm[ns3]'``); prints the figures, a line per target.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from zswarm.protocol import scenario as scn
from zswarm.protocol.links import models as link_models
from zswarm.protocol.links import radio

POSE_BYTES = 120
DT_S = 0.05
DISTANCES_M = tuple(float(d) for d in range(0, 155, 5))
CROWDS = ((10, 6.0), (30, 6.0), (50, 6.0), (10, 1.0), (30, 1.0), (50, 1.0))
SQUARE_M = 20.0
SHARE_TOL = 0.05
CROWD_TOL = 0.20


def table(**over: Any) -> dict[str, Any]:
    """``[network.radio]`` with its defaults, shadowing off, and ``over``."""
    base = scn._table({}, radio.KEYS, "network.radio.")
    return {**base, "shadowing_db": 0.0, **over}


def drive(model: str, tab: dict[str, Any], xy: np.ndarray, ticks: int, seed: int) -> dict[str, float]:
    """Run a channel alone for ``ticks`` ticks with every robot sending: the delivered
    share, the median delay of the delivered (ms) and the wall ms per tick."""
    n = len(xy)
    ch = link_models.channel(model, tab, n, seed=seed, dt_s=DT_S)
    live = np.ones(n, dtype=bool)
    sizes = [POSE_BYTES] * n
    got = total = 0
    delays: list[np.ndarray] = []
    t0 = time.perf_counter()
    for k in range(ticks):
        for d in ch.offer(k, xy, sizes, live) + ch.advance():
            ok = d.cause == radio.DELIVERED
            ok[d.src] = False
            got += int(ok.sum())
            total += n - 1
            delays.append(d.delay_s[ok])
    wall = time.perf_counter() - t0
    close = getattr(ch, "close", None)
    if close is not None:
        close()
    every = np.concatenate(delays) if delays else np.zeros(0)
    return {"share": got / total if total else float("nan"),
            "delay_ms_p50": float(np.median(every)) * 1e3 if len(every) else float("nan"),
            "ms_per_tick": wall / ticks * 1e3}


def crowd_places(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng([seed, n])
    return rng.uniform(0.0, SQUARE_M, (n, 2))


def compare(distance_ticks: int, crowd_ticks: int, seed: int, over: dict[str, Any],
            models: tuple[str, str] = ("radio", "ns3")) -> dict[str, Any]:
    """Every figure of both models: {"distance": [...], "crowd": [...]}."""
    out: dict[str, Any] = {"distance": [], "crowd": [], "seed": seed, "set": over,
                           "distance_ticks": distance_ticks, "crowd_ticks": crowd_ticks}
    for d_m in DISTANCES_M:
        xy = np.array([[0.0, 0.0], [d_m, 0.0]])
        row: dict[str, Any] = {"distance_m": d_m}
        for m in models:
            row[m] = drive(m, table(**over), xy, distance_ticks, seed)["share"]
        out["distance"].append(row)
    for n, rate in CROWDS:
        row = {"n": n, "rate_mbps": rate}
        for m in models:
            row[m] = drive(m, table(**dict(over, rate_mbps=rate)), crowd_places(n, seed), crowd_ticks, seed)
        out["crowd"].append(row)
    return out


def verdicts(fig: dict[str, Any], a: str = "radio", b: str = "ns3") -> list[tuple[str, bool]]:
    """One line per target: the worst distance difference, and each crowd's share and
    median delay against ns-3's."""
    worst = max(fig["distance"], key=lambda r: abs(r[a] - r[b]))
    lines = [(f"distance: worst |{a} - {b}| = {abs(worst[a] - worst[b]):.3f} at {worst['distance_m']:g} m "
              f"(<= {SHARE_TOL})", abs(worst[a] - worst[b]) <= SHARE_TOL)]
    for r in fig["crowd"]:
        for key in ("share", "delay_ms_p50"):
            x, y = r[a][key], r[b][key]
            rel = x / y - 1.0
            lines.append((f"N={r['n']} at {r['rate_mbps']:g} Mbit/s {key}: {x:.3f} vs {y:.3f} ({rel:+.1%}, "
                          f"within {CROWD_TOL:.0%})", abs(rel) <= CROWD_TOL))
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zswarm.experiments.radio_vs_ns3",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--distance-ticks", type=int, default=2000, help="ticks at each distance (default 2000)")
    ap.add_argument("--crowd-ticks", type=int, default=200, help="ticks of each crowd (default 200)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a network.radio key for both models (e.g. fading=\"none\")")
    ap.add_argument("--json", metavar="FILE", help="also write every figure")
    args = ap.parse_args(argv)
    if link_models.problem({"model": "ns3", "radio": table()}) is not None:
        print("radio_vs_ns3: ns-3 is not installed here: pip install 'zswarm[ns3]'", file=sys.stderr)
        return 2
    over: dict[str, Any] = {}
    for s in args.set:
        key, _, value = s.partition("=")
        over[key.removeprefix("network.radio.")] = json.loads(value)
    fig = compare(args.distance_ticks, args.crowd_ticks, args.seed, over)
    print("distance_m  radio   ns3")
    for r in fig["distance"]:
        print(f"{r['distance_m']:10g}  {r['radio']:.3f}  {r['ns3']:.3f}")
    print("N   Mbit/s  share radio / ns3   median delay ms radio / ns3   ms per tick radio / ns3")
    for r in fig["crowd"]:
        a, b = r["radio"], r["ns3"]
        print(f"{r['n']:<3d} {r['rate_mbps']:<6g}  {a['share']:.3f} / {b['share']:.3f}       "
              f"{a['delay_ms_p50']:6.2f} / {b['delay_ms_p50']:6.2f}            "
              f"{a['ms_per_tick']:.2f} / {b['ms_per_tick']:.2f}")
    lines = verdicts(fig)
    for text, ok in lines:
        print(("ok    " if ok else "MISSED ") + text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(fig, verdicts=[{"line": t, "ok": ok} for t, ok in lines]), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
