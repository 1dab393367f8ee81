"""Leader-follower geometry shared by the robots' l-phi law and the world's checks.

The follower's reference point is ``d_m`` ahead of its axle centre; ``l`` is its distance
from the leader's centre and ``phi`` its bearing from the leader's heading, counter-clockwise
positive, wrapped to (-pi, pi] (paper eqs. 2-5). Plain floats: no I/O.
"""
from __future__ import annotations

import math


def wrap_rad(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    w = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def l_phi(leader_x_m: float, leader_y_m: float, leader_theta_rad: float, follower_x_m: float,
          follower_y_m: float, follower_theta_rad: float, d_m: float) -> tuple[float, float]:
    """(l_m, phi_rad) of a follower with respect to its leader (phi is 0 when l is 0)."""
    dx = follower_x_m + d_m * math.cos(follower_theta_rad) - leader_x_m
    dy = follower_y_m + d_m * math.sin(follower_theta_rad) - leader_y_m
    l_m = math.hypot(dx, dy)
    phi_rad = wrap_rad(math.atan2(dy, dx) - leader_theta_rad) if l_m > 0.0 else 0.0
    return l_m, phi_rad
