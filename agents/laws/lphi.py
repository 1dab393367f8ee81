"""Pure leader-follower l-phi control (paper Figure 7): each follower holds its (l, phi)
slot behind its leader by I/O feedback linearisation and ignores obstacles; the formation
leader flies law (11) on the target's pull and the obstacles' push (zswarm.agents.lphi)."""
from __future__ import annotations

from typing import Any

from zswarm.agents import lphi as lf
from zswarm.agents.laws import Decision, Observation, Setup

LEADER_FOLLOWER = True
MEANING = "lphi (leader-follower l-phi control; followers ignore obstacles)"


def law(obs: Observation, setup: Setup, memory: dict[str, Any]) -> Decision:
    """Pure leader-follower l-phi (paper Figure 7): followers ignore obstacles."""
    slot = lf.slot_of(setup)
    if slot is None:
        return lf.leader_law(obs, setup, memory)
    a, b = lf.follower_lphi(obs, setup, slot)
    return Decision(alpha_mps2=a, beta_radps2=b, mode="lphi", weight=0.0)
