"""Control law (11) as docs/design.md (section 7) reads it, with a sound phi' and phi''. Pure maths.

``alpha = F . (cos theta, sin theta) - k1 v`` (the force projected on the heading),
``beta = -k2 e - k3 (omega - phi') + phi''`` with ``phi = atan2(F_y, F_x)`` and
``e = wrap(theta - phi)``.

- phi' is analytic: ``phi' = (F x F') / |F|^2``, where F' is the directional derivative
  of the force field along the current velocities of every robot it depends on
  (computed by the caller); no differencing of noisy headings.
- phi'' is the finite difference of phi' over one tick, low-pass filtered (time constant
  tau) and clipped to +-phi_ddot_max.
- Dead band: when |F| falls to the dead band, phi means nothing. Heading tracking is
  weighted by ``s = smoothstep((|F| - db) / db)`` (0 at db, 1 at 2 db) and the rest of
  beta only damps the turn rate (``-k3 omega``): no jump in the command at the edge.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from zswarm.agents.law_io import Decision
from zswarm.protocol import geometry

if TYPE_CHECKING:
    from zswarm.agents.potential import Point
    from zswarm.protocol.config import Gains

wrap = geometry.wrap_rad     # angle wrapped to (-pi, pi]


def smoothstep(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


@dataclass
class HeadingMemory:
    """What law (11) keeps between ticks for phi''."""
    prev_phi_dot: float | None = None
    phi_ddot: float = 0.0


def law11(*, theta_rad: float, v_mps: float, omega_radps: float, force: Point,
          force_dot: Point, gains: Gains, dt_s: float, memory: HeadingMemory,
          phi_dot_max_radps: float = 10.0, mode: str = "", weight: float = 1.0,
          potential: float | None = None) -> Decision:
    """Law (11) on the force F and its rate F' (module text) as the law's ``Decision``:
    ``active`` when heading tracking is fully on (the dead band's smoothstep at 1);
    ``mode`` and ``weight``, the caller's, are carried into it. ``potential``: the
    potential part of this robot's share of W (eq. 12) that the force pass found (half of
    each pair potential it is in, a third of each of its triangles', half of each safety
    potential with a robot it knows, the target potential at its centroid estimate, its
    obstacle potentials: ``zswarm.agents.force_rate.force_and_rate``); the Decision then
    carries the whole share, that and the robot's own k2 e^2 / 2 + e'^2 / 2 + v^2 / 2 with
    e' = omega - phi'. The shares of all robots sum to W with each pair counted once."""
    fx, fy = float(force[0]), float(force[1])
    dfx, dfy = float(force_dot[0]), float(force_dot[1])
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    alpha = fx * c + fy * s - gains.k1 * v_mps
    norm2 = fx * fx + fy * fy
    norm = math.sqrt(norm2)
    db = gains.force_dead_band
    tracking = smoothstep((norm - db) / db)
    if tracking > 0.0:
        phi = math.atan2(fy, fx)
        phi_dot = (fx * dfy - fy * dfx) / norm2
        phi_dot = max(-phi_dot_max_radps, min(phi_dot_max_radps, phi_dot))
    else:
        phi, phi_dot = theta_rad, 0.0
    if memory.prev_phi_dot is None or tracking == 0.0:
        raw = 0.0
    else:
        raw = (phi_dot - memory.prev_phi_dot) / dt_s
    tau = gains.phi_ddot_tau_s
    memory.phi_ddot += dt_s / (tau + dt_s) * (raw - memory.phi_ddot)
    lim = gains.phi_ddot_max_radps2
    memory.phi_ddot = max(-lim, min(lim, memory.phi_ddot))
    memory.prev_phi_dot = phi_dot if tracking > 0.0 else None
    e = wrap(theta_rad - phi)
    track = -gains.k2 * e - gains.k3 * (omega_radps - phi_dot) + memory.phi_ddot
    hold = -gains.k3 * omega_radps
    beta = tracking * track + (1.0 - tracking) * hold
    share = 0.0
    if potential is not None:
        e_dot = omega_radps - phi_dot
        share = potential + 0.5 * gains.k2 * e ** 2 + 0.5 * e_dot ** 2 + 0.5 * v_mps ** 2
    return Decision(alpha_mps2=alpha, beta_radps2=beta, force=(fx, fy), phi_rad=phi,
                    phi_dot_radps=phi_dot, e_rad=e, active=tracking >= 1.0, mode=mode,
                    weight=weight, lyapunov_share=share)
