"""Leader-follower l-phi control (paper eqs. 2-5, after Das et al. 2002) and the paper's
combination with the potential function near obstacles (section 4.2). Pure maths.

Geometry: the follower's reference point is d ahead of its axle centre,
``p2 = (x2 + d cos th2, y2 + d sin th2)``; ``l = |p2 - p1|``, ``phi = wrap(atan2(p2 - p1) - th1)``
(counter-clockwise from the leader's heading) and ``gamma = th1 + phi - th2``.

The feedback-linearising law (eq. 5: ``l' = a1 (l_d - l)``, ``phi' = a2 (phi_d - phi)``) is
solved without the division by cos(gamma) (docs/design.md, section 7): with
``A = a1 (l_d - l) + v1 cos phi`` and ``B = a2 l (phi_d - phi) - v1 sin phi + l omega1``,
``v2 = A cos gamma - B sin gamma`` and ``omega2 = (A sin gamma + B cos gamma) / d``; the 2x2
system has determinant d, so the only singularity is l -> 0 (phi undefined). There the
bearing term is dropped (phi is taken as phi_d), which keeps the command finite.

Our robots take accelerations: an inner loop ``alpha = k_v (v2 - v)``,
``beta = k_omega (omega2 - omega)`` tracks (v2, omega2), clipped to the speed limits.
"""
from __future__ import annotations

import math
from typing import Any

from zswarm.agents import force_rate
from zswarm.agents import potential as pot
from zswarm.agents.control import smoothstep, wrap
from zswarm.agents.laws import Decision, Observation, Setup, law11_decision
from zswarm.protocol import geometry
from zswarm.protocol.config import Follower, Gains, Limits
from zswarm.protocol.kinematics import Kin

L_MIN_M = 1e-9


def lphi_of(leader: Kin, follower: Kin, d_m: float) -> tuple[float, float, float]:
    """(l_m, phi, gamma) of a follower with respect to its leader."""
    l_m, phi = geometry.l_phi(leader.x_m, leader.y_m, leader.theta_rad, follower.x_m,
                            follower.y_m, follower.theta_rad, d_m)
    if l_m <= L_MIN_M:
        phi = 0.0
    gamma = leader.theta_rad + phi - follower.theta_rad
    return l_m, phi, gamma


def lphi_rates(l_m: float, phi: float, gamma: float, v1: float, w1: float, v2: float, w2: float,
               d_m: float) -> tuple[float, float]:
    """(l', phi') of eq. (2)."""
    l_dot = v2 * math.cos(gamma) - v1 * math.cos(phi) + d_m * w2 * math.sin(gamma)
    phi_dot = (v1 * math.sin(phi) - v2 * math.sin(gamma) + d_m * w2 * math.cos(gamma) - l_m * w1) / l_m
    return l_dot, phi_dot


def lphi_control(l_m: float, phi: float, gamma: float, v1: float, w1: float, l_d: float, phi_d: float,
                 a1: float, a2: float, d_m: float) -> tuple[float, float]:
    """(v2, omega2) that make l' = a1 (l_d - l_m) and phi' = a2 (phi_d - phi) (eqs. 3-5)."""
    if l_m < L_MIN_M:
        phi = phi_d            # no bearing at l_m = 0: drop the phi error term
    A = a1 * (l_d - l_m) + v1 * math.cos(phi)
    B = a2 * l_m * wrap(phi_d - phi) - v1 * math.sin(phi) + l_m * w1
    v2 = A * math.cos(gamma) - B * math.sin(gamma)
    w2 = (A * math.sin(gamma) + B * math.cos(gamma)) / d_m
    return v2, w2


def inner_loop(v_des: float, w_des: float, v: float, w: float, gains: Gains, limits: Limits
               ) -> tuple[float, float]:
    """Accelerations that track (v_des, w_des), the targets clipped to the speed limits."""
    v_des = max(max(-limits.max_speed_mps, gains.lphi_min_speed_mps), min(limits.max_speed_mps, v_des))
    w_des = max(-limits.max_omega_radps, min(limits.max_omega_radps, w_des))
    return gains.lphi_inner_k_v * (v_des - v), gains.lphi_inner_k_omega * (w_des - w)


Vec2 = tuple[float, float]      # (x, y) of a force or its rate
Slot = Follower     # a follower's l-phi slot behind its leader


def slot_of(setup: Setup) -> Slot | None:
    return setup.follower


def leader_law(obs: Observation, setup: Setup, memory: dict[str, Any]) -> Decision:
    """The formation leader: law (11) on the target's pull and the obstacles' push, with F'
    by the chain rule (``zswarm.agents.force_rate.leader_force_and_rate``)."""
    force, force_dot = force_rate.leader_force_and_rate(setup, obs.own.xy, obs.own.velocity)
    return law11_decision(obs, setup, memory, force, force_dot, "leader")


def follower_lphi(obs: Observation, setup: Setup, slot: Slot) -> tuple[float, float]:
    """(alpha, beta) of pure l-phi control toward the slot behind ``slot.leader``."""
    g = setup.gains
    lead = obs.neighbours.get(slot.leader)
    if lead is None:                       # leader unknown (lost): brake
        return -g.lphi_inner_k_v * obs.own.v_mps, -g.lphi_inner_k_omega * obs.own.omega_radps
    l_m, phi, gamma = lphi_of(lead, obs.own, g.lphi_d_m)
    v2, w2 = lphi_control(l_m, phi, gamma, lead.v_mps, lead.omega_radps, slot.l_m, slot.phi_rad,
                          g.lphi_a1, g.lphi_a2, g.lphi_d_m)
    return inner_loop(v2, w2, obs.own.v_mps, obs.own.omega_radps, g, setup.limits)


def follower_force(obs: Observation, setup: Setup, slot: Slot) -> tuple[Vec2, Vec2]:
    """(F, F') of a follower's field near an obstacle: the formation potential toward its
    slot (eq. 6-7 with d = 0, acting on the reference point), the obstacles' repulsion and
    the bounded safety repulsion from every other robot inside the safety distance
    (``zswarm.agents.force_rate.follower_force_and_rate``)."""
    own, lead = obs.own, obs.neighbours.get(slot.leader)
    return force_rate.follower_force_and_rate(
        setup, (own.x_m, own.y_m, own.theta_rad, own.v_mps, own.omega_radps),
        None if lead is None else (lead.x_m, lead.y_m, lead.theta_rad, lead.v_mps, lead.omega_radps),
        slot.l_m, slot.phi_rad, {j: k.xy for j, k in obs.neighbours.items()},
        {j: k.velocity for j, k in obs.neighbours.items()})


def blend_weight(obs: Observation, setup: Setup) -> float:
    """Weight of the potential law in the combination: 0 outside every obstacle's influence
    region and with no robot inside the safety distance; rising smoothly (smoothstep over
    ``blend_ramp_m``) to ``blend_weight`` inside. Continuous in the robot's position, so the
    command never jumps at the switch."""
    g = setup.gains
    ramp = g.blend_ramp_m
    gap = pot.obstacle_gap(obs.own.xy, setup.obstacles, setup.robot_radius_m)
    w_obs = smoothstep((g.obstacle_influence_m - gap) / ramp)
    w_safe = 0.0
    if g.safety_k > 0:
        for k in obs.neighbours.values():
            w_safe = max(w_safe, smoothstep((g.safety_distance_m - math.dist(obs.own.xy, k.xy)) / ramp))
    return g.blend_weight * max(w_obs, w_safe)
