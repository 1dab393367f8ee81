"""The in-process reference: the same world core and agent cores stepped in one process,
with the same lockstep rule. A distributed lockstep run must match it bit for bit."""
from __future__ import annotations

import time

from agents.core import AgentCore
from protocol.config import robot_config, world_config
from world.core import WorldCore


def run(sc: dict, *, on_tick=None) -> tuple[WorldCore, float]:
    world = WorldCore(world_config(sc))
    agents = {rid: AgentCore(robot_config(sc, rid)) for rid in world.ids}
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
        world.observe_diagnostics({rid: agents[rid].book.rows[-1] for rid in commands})
        for s in states:                       # the reports keep the agents' memory bounded
            if agents[s.robot_id].report_due(s.tick):
                agents[s.robot_id].report(s.tick)
        if on_tick:
            on_tick(world, states, commands, a, b, events)
    return world, time.perf_counter() - start
