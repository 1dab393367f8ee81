"""The in-process reference: the same world core and agent cores stepped in one process,
with the same lockstep rule. A distributed lockstep run must match it bit for bit.

The robots' reports take the world's own path (``zswarm.world.reports``): diagnostics are
handed on in tick order once every robot has reported them, as in the world process.
``Stepper`` writes a run directory as it steps (``zswarm.Simulation``), ``write_run``
all at once (``zswarm.run(..., in_process=True)``).
"""
from __future__ import annotations

import os
import time

from zswarm.agents.core import AgentCore
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config, world_config
from zswarm.world import lies, record
from zswarm.world.core import WorldCore, event_text
from zswarm.world.lies import LieWatch
from zswarm.world.reports import ReportsByTick, drop_ratio


class InProcess:
    def __init__(self, sc: dict) -> None:
        self.world = WorldCore(world_config(sc))
        self.agents = {rid: AgentCore(robot_config(sc, rid)) for rid in self.world.ids}
        self.reports = ReportsByTick(self.world.ids, realtime=False)
        config = self.world.config
        self.lies = (LieWatch(config.attacks, self.world.ids, config.limits.radius_m)
                     if config.attacks else None)

    def step(self, *, on_tick=None, on_released=None) -> None:
        """One lockstep tick: states out, poses to the other robots, every robot's command,
        the world's step, the reports due (``on_tick``, ``on_released``: as ``run`` says)."""
        world, agents = self.world, self.agents
        states = world.states()
        poses = [agents[s.robot_id].pose_of(s) for s in states]
        if self.lies:                  # as the world's router sees the liars' poses pass
            for p in poses:
                if p.robot_id in self.lies.liars:
                    self.lies.on_claim(p.robot_id, p.tick, p.kin.x_m, p.kin.y_m)
            self.lies.observe(world.tick, world.t_s, world.state.copy(), world.live)
        for p in poses:                # tick-k poses are usable from tick k+1 on
            for rid, agent in agents.items():
                if rid != p.robot_id:
                    agent.receive(p)
        commands = {s.robot_id: agents[s.robot_id].decide(s) for s in states}
        a, b, events = world.step(commands)
        if on_tick:
            on_tick(world, states, commands, a, b, events)
        for s in states:
            if agents[s.robot_id].report_due(s.tick):
                self.reports.take(agents[s.robot_id].report(s.tick))
        self._release(self.reports.complete_through(world.live, world.tick), on_released)

    def finish(self, *, on_released=None) -> None:
        """The final reports, as the world asks for them when the run has ended."""
        for rid in self.world.live:
            self.reports.take(self.agents[rid].report(self.world.tick - 1, final=True))
        self._release(self.world.tick, on_released)

    def run(self, *, on_tick=None, on_released=None) -> float:
        """Step to the end; ``on_tick(world, states, commands, a, b, events)`` after each
        step, ``on_released(released, events)`` for each block of ticks whose diagnostics are
        complete (``zswarm.world.reports.Released``, with the events they bring).
        Returns the wall time of the loop in seconds."""
        start = time.perf_counter()
        while not self.world.finished:
            self.step(on_tick=on_tick, on_released=on_released)
        self.finish(on_released=on_released)
        return time.perf_counter() - start

    def _release(self, upto: int, on_released) -> None:
        if upto <= self.reports.released:
            return
        rel = self.reports.release(upto)
        events = self.world.observe_diagnostics(rel)
        if on_released:
            on_released(rel, events)


def run(sc: dict, *, on_tick=None) -> tuple[WorldCore, float]:
    ref = InProcess(sc)
    wall = ref.run(on_tick=on_tick)
    return ref.world, wall


def write_run(sc: dict, run_dir: str) -> dict:
    """Run ``sc`` in this process into ``run_dir`` (made by ``zswarm.launching.rundir.prepare``):
    scenario.toml, trajectory.csv (the bytes of a lockstep run), trajectory.parquet,
    diagnostics.csv and summary.json (no replay, no process or timing figures)."""
    stepper = Stepper(sc, run_dir)
    try:
        stepper.step(None)
    finally:
        stepper.close()
    return stepper.summary()


class Stepper:
    """The in-process run writing its run directory as it steps: trajectory and diagnostics
    as the world process writes them, the summary once the run has ended."""

    def __init__(self, sc: dict, run_dir: str) -> None:
        record.write_atomic(os.path.join(run_dir, "scenario.toml"), scn.dumps(sc))
        self.sc, self.run_dir = sc, run_dir
        flush = sc["runtime"]["flush_every_ticks"]
        self.ref = InProcess(sc)
        self.traj = record.TrajectoryWriter(os.path.join(run_dir, "trajectory.csv"), flush)
        self.diag = record.DiagnosticsWriter(os.path.join(run_dir, "diagnostics.csv"), flush, self.ref.lies)
        self.events: list[dict] = []
        self.wall_s = 0.0
        self.ended: dict | None = None

    def _add(self, evs: list[dict]) -> None:
        for ev in evs:
            kind, robots, text, obstacle = event_text(ev)
            self.events.append({"kind": kind, "t_s": ev["t_s"], "tick": ev["tick"], "robots": robots,
                                "obstacle": obstacle, "text": text})

    def _on_tick(self, world, states, commands, a, b, evs) -> None:
        rows = [(s.kin.x_m, s.kin.y_m, s.kin.theta_rad, s.kin.v_mps, s.kin.omega_radps) for s in states]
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
        s.update(lies.summary_fields(self.ref.lies, self.ref.reports.suspicions,
                                     world.config.attacks, world.dt_s))
        s["versions"] = record.versions()
        return s
