"""The paper's combination (section 4.2, Figure 8): l-phi control, blended with law (11) on
the follower's own potential field inside an obstacle's influence region or near another
robot (zswarm.agents.lphi: the blend weight and the field)."""
from __future__ import annotations

from dataclasses import replace
from typing import Any

from zswarm.agents import lphi as lf
from zswarm.agents.laws import Decision, Observation, Setup, law11_decision

LEADER_FOLLOWER = True
MEANING = "combined (l-phi, blended with law 11 near obstacles and other robots)"


def law(obs: Observation, setup: Setup, memory: dict[str, Any]) -> Decision:
    """The paper's combination (Figure 8): l-phi, blended with law (11) on the follower's
    potential field inside an obstacle's influence region or near another robot."""
    slot = lf.slot_of(setup)
    if slot is None:
        return lf.leader_law(obs, setup, memory)
    a_l, b_l = lf.follower_lphi(obs, setup, slot)
    w = lf.blend_weight(obs, setup)
    force, force_dot = lf.follower_force(obs, setup, slot)
    p = law11_decision(obs, setup, memory, force, force_dot, "blend", w)   # keeps phi'' memory warm
    if w <= 0.0:
        return replace(p, alpha_mps2=a_l, beta_radps2=b_l, active=False, mode="lphi", weight=0.0)
    alpha = (1 - w) * a_l + w * p.alpha_mps2
    floor = setup.gains.lphi_min_speed_mps
    if floor > -setup.limits.max_speed_mps:     # the blend must not drive it below the floor
        alpha = max(alpha, (floor - obs.own.v_mps) / obs.dt_s)
    return replace(p, alpha_mps2=alpha, beta_radps2=(1 - w) * b_l + w * p.beta_radps2)
