"""The in-process reference: the same world core and agent cores stepped in one process,
with the same lockstep rule. A distributed lockstep run must match it bit for bit.

The robots' reports take the world's own path (``zswarm.world.reports``): diagnostics are
handed on in tick order once every robot has reported them, as in the world process.
``write_run`` makes a run directory of it (``zswarm.run(..., in_process=True)``).
"""
from __future__ import annotations

import os
import time

from zswarm.agents.core import AgentCore
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import robot_config, world_config
from zswarm.world import record
from zswarm.world.core import WorldCore, event_text
from zswarm.world.reports import ReportsByTick, drop_ratio


class InProcess:
    def __init__(self, sc: dict) -> None:
        self.world = WorldCore(world_config(sc))
        self.agents = {rid: AgentCore(robot_config(sc, rid)) for rid in self.world.ids}
        self.reports = ReportsByTick(self.world.ids, realtime=False)

    def run(self, *, on_tick=None, on_released=None) -> float:
        """Step to the end; ``on_tick(world, states, commands, a, b, events)`` after each
        step, ``on_released(tick, rows, events)`` for each tick whose diagnostics are complete
        (with the events they bring).
        Returns the wall time of the loop in seconds."""
        world, agents = self.world, self.agents
        start = time.perf_counter()
        while not world.finished:
            states = world.states()
            poses = [AgentCore.pose_of(s) for s in states]
            for p in poses:            # tick-k poses are usable from tick k+1 on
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
        for rid in world.live:                 # the final reports, as the world asks for them
            self.reports.take(agents[rid].report(world.tick - 1, final=True))
        self._release(world.tick, on_released)
        return time.perf_counter() - start

    def _release(self, upto: int, on_released) -> None:
        if upto <= self.reports.released:
            return
        ticks, _ = self.reports.release(upto)
        for t, rows in ticks:
            events = self.world.observe_diagnostics(rows, t)
            if on_released:
                on_released(t, rows, events)


def run(sc: dict, *, on_tick=None) -> tuple[WorldCore, float]:
    ref = InProcess(sc)
    wall = ref.run(on_tick=on_tick)
    return ref.world, wall


def write_run(sc: dict, run_dir: str) -> dict:
    """Run ``sc`` in this process into ``run_dir`` (made by ``zswarm.rundir.prepare``):
    scenario.toml, trajectory.csv (the bytes of a lockstep run), trajectory.parquet,
    diagnostics.csv and summary.json (no replay, no process or timing figures)."""
    record.write_atomic(os.path.join(run_dir, "scenario.toml"), scn.dumps(sc))
    flush = sc["runtime"]["flush_every_ticks"]
    ref = InProcess(sc)
    traj = record.TrajectoryWriter(os.path.join(run_dir, "trajectory.csv"), flush)
    diag = record.DiagnosticsWriter(os.path.join(run_dir, "diagnostics.csv"), flush)
    events = []

    def add(evs):
        for ev in evs:
            kind, robots, text, obstacle = event_text(ev)
            events.append({"kind": kind, "t_s": ev["t_s"], "tick": ev["tick"], "robots": robots,
                           "obstacle": obstacle, "text": text})

    def on_tick(world, states, commands, a, b, evs):
        rows = [(s.x_m, s.y_m, s.theta_rad, s.v_mps, s.omega_radps) for s in states]
        traj.write_tick(states[0].tick, states[0].t_s, world.ids, rows, a, b)
        add(evs)

    def on_released(tick, rows, evs):
        diag.write_rows(tick, ref.world.ids, rows, ref.reports.mode_of)
        add(evs)
    try:
        wall = ref.run(on_tick=on_tick, on_released=on_released)
    finally:
        traj.close()
        diag.close()
    record.write_parquet(os.path.join(run_dir, "trajectory.csv"))
    world = ref.world
    summary = {"status": world.status, "reason": world.progress.reason,
               "scenario": sc["name"], "run_id": None, "clock": "lockstep", "seed": sc["seed"],
               "law": sc["formation"]["law"], "in_process": True, **world.metrics(),
               "wall_time_s": wall, "loop_wall_s": wall,
               "ticks_per_wall_s": world.tick / wall if wall else None,
               "events": events,
               "lost_robots": [], "links": ref.reports.links_summary()}
    summary["drop_ratio"] = drop_ratio(summary["links"])
    summary["versions"] = record.versions()
    record.write_json_atomic(os.path.join(run_dir, "summary.json"), summary)
    return summary
