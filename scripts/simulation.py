"""A run stepped in this process, from a notebook: ``zswarm.Simulation``.

    sim = zswarm.Simulation("scenarios/paper_potential.toml")
    sim.step(100)                 # 100 lockstep ticks of the world and every robot
    sim.poses()                   # a data frame, one row per robot
    sim.step(n=None)              # on to the end (arrival, a stall or the time limit)
    sim.summary()["arrival_time_s"], sim.run().trajectory()

The world and robot cores are the ones a real run's processes hold, stepped with the
lockstep rule of ``zswarm.centralized`` (the reference a distributed run equals): a
simulation stepped to its end leaves the run directory ``zswarm.run(...,
in_process=True)`` leaves, byte for byte, however its steps were cut.
"""
from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

from zswarm.centralized import InProcess
from zswarm.protocol import scenario as scn
from zswarm.world import record
from zswarm.world.core import event_text
from zswarm.world.reports import drop_ratio

POSE_COLUMNS = ("robot_id", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "live")


class Stepper:
    """The in-process run writing its run directory as it steps: trajectory and diagnostics
    as the world process writes them, the summary once the run has ended."""

    def __init__(self, sc: dict, run_dir: str) -> None:
        record.write_atomic(os.path.join(run_dir, "scenario.toml"), scn.dumps(sc))
        self.sc, self.run_dir = sc, run_dir
        flush = sc["runtime"]["flush_every_ticks"]
        self.ref = InProcess(sc)
        self.traj = record.TrajectoryWriter(os.path.join(run_dir, "trajectory.csv"), flush)
        self.diag = record.DiagnosticsWriter(os.path.join(run_dir, "diagnostics.csv"), flush)
        self.events: list[dict] = []
        self.wall_s = 0.0
        self.ended: dict | None = None

    def _add(self, evs: list[dict]) -> None:
        for ev in evs:
            kind, robots, text, obstacle = event_text(ev)
            self.events.append({"kind": kind, "t_s": ev["t_s"], "tick": ev["tick"], "robots": robots,
                                "obstacle": obstacle, "text": text})

    def _on_tick(self, world, states, commands, a, b, evs) -> None:
        rows = [(s.x_m, s.y_m, s.theta_rad, s.v_mps, s.omega_radps) for s in states]
        self.traj.write_tick(states[0].tick, states[0].t_s, world.ids, rows, a, b)
        self._add(evs)

    def _on_released(self, rel, evs: list[dict]) -> None:
        self.diag.write_block(rel)
        self._add(evs)

    def step(self, n: int | None) -> int:
        """Up to ``n`` ticks (``None``: to the end); the ticks stepped. The run's end writes
        its files whole."""
        start, k = time.perf_counter(), 0
        world = self.ref.world
        while not world.finished and (n is None or k < n):
            self.ref.step(on_tick=self._on_tick, on_released=self._on_released)
            k += 1
        if world.finished and self.ended is None:
            self.ref.finish(on_released=self._on_released)
            self.wall_s += time.perf_counter() - start
            self._end()
        else:
            self.wall_s += time.perf_counter() - start
        return k

    def close(self) -> None:
        self.traj.close()
        self.diag.close()

    def _end(self) -> None:
        self.close()
        record.write_parquet(os.path.join(self.run_dir, "trajectory.csv"))
        self.ended = self.summary()
        from zswarm.world.ledger import write_links_csv
        write_links_csv(self.run_dir, self.ended["links"], self.ref.world.ledger)
        record.write_json_atomic(os.path.join(self.run_dir, "summary.json"), self.ended)

    def summary(self) -> dict:
        """summary.json's content: the run's outcome once it has ended, its figures so far
        (status ``running``) before."""
        if self.ended is not None:
            return self.ended
        world, wall, sc = self.ref.world, self.wall_s, self.sc
        s = {"status": world.status if world.finished else "running",
             "reason": world.progress.reason,
             "scenario": sc["name"], "run_id": None, "clock": "lockstep", "seed": sc["seed"],
             "law": sc["formation"]["law"], "in_process": True, **world.metrics(),
             "wall_time_s": wall, "loop_wall_s": wall,
             "ticks_per_wall_s": world.tick / wall if wall else None,
             "events": list(self.events), "lost_robots": [],
             "links": self.ref.reports.links_summary()}
        s["drop_ratio"] = drop_ratio(s["links"])
        s["versions"] = record.versions()
        return s


class Simulation:
    """The world and every robot of a scenario in this process, stepped when asked.

    ``scenario``: a table from ``zswarm.load_scenario`` or a file path (with ``overrides``
    and ``seed``). ``out``: the run directory it writes (a new temporary one by default;
    one that holds files only with ``overwrite``)."""

    def __init__(self, scenario: Mapping[str, Any] | str, out: str | None = None, *,
                 overrides: Sequence[str] = (), seed: int | None = None,
                 overwrite: bool = False) -> None:
        from zswarm.api import prepare_out, resolve
        sc = resolve(scenario, overrides, seed)
        self.path = prepare_out(sc, out, overwrite)
        self._stepper = Stepper(sc, self.path)

    @property
    def done(self) -> bool:
        """The run has ended: arrived, stalled or out of time (its files are written)."""
        return self._stepper.ended is not None

    @property
    def tick(self) -> int:
        """The next tick to step (the number of ticks stepped so far)."""
        return self._stepper.ref.world.tick

    @property
    def t_s(self) -> float:
        """Simulated time, seconds."""
        return float(self._stepper.ref.world.t_s)

    def step(self, n: int | None = 1) -> int:
        """Step ``n`` lockstep ticks (``None``: to the end), fewer if the run ends first;
        returns how many were stepped (0 once ``done``)."""
        if n is not None and (type(n) is not int or n < 0):
            raise ValueError(f"n: expected a count >= 0 or None, got {n!r}")
        try:
            return self._stepper.step(n)
        except BaseException:
            self._stepper.close()             # what was written stays whole
            raise

    def poses(self):
        """One row per robot, now: robot_id, x_m, y_m, theta_rad, v_mps, omega_radps and
        whether it is live."""
        import pandas as pd
        world = self._stepper.ref.world
        rows = [(rid, *map(float, world.state[k]), rid in world.live) for k, rid in enumerate(world.ids)]
        return pd.DataFrame(rows, columns=list(POSE_COLUMNS))

    def summary(self) -> dict:
        """What summary.json holds (its figures so far, status ``running``, until ``done``)."""
        return self._stepper.summary()

    def run(self):
        """Step to the end and return the ``zswarm.Run`` of the directory it wrote."""
        from zswarm.api import open_run
        self.step(None)
        return open_run(self.path)

    def __repr__(self) -> str:
        state = self.summary()["status"] if self.done else f"tick {self.tick}"
        return f"Simulation({self._stepper.sc['name']!r}, {state}, {self.path!r})"
