"""Potential-function formation control with law (11) (the paper's section 3): F and F'
in one pass of the force field (zswarm.agents.force_rate), law (11) on them."""
from __future__ import annotations

from typing import Any

from zswarm.agents.laws import Decision, Observation, Setup, force_and_rate, law11_decision

LEADER_FOLLOWER = False
MEANING = "potential (law 11 on the formation's potential field)"


def law(obs: Observation, setup: Setup, memory: dict[str, Any]) -> Decision:
    """Potential-function formation control with law (11)."""
    found: dict[str, Any] = {}
    force, force_dot = force_and_rate(obs, setup, centroids=found)
    return law11_decision(obs, setup, memory, force, force_dot, "potential", potential=found["potential"])
