"""The safety certificate's constants, from the robot's limits: pure maths without I/O.

The filter (zswarm.agents.barrier) builds its rows from these numbers, and the scenario's
checks at load (zswarm.protocol.scenario) refuse what would make them false, so both read
the same functions. Every quantity is of the point ``p`` a distance ``d`` (``safety.point_m``)
ahead of the axle, the double integrator of docs/design.md section 7:
``p' = R(theta) (v, d omega)`` and ``p'' = R(theta) (alpha - d omega^2, d beta + v omega)``.

- ``point_speed_bound_mps``: ``|p'| <= sqrt(v_max^2 + d^2 omega_max^2)`` for every robot,
  whatever its law (the world clips v and omega to their limits).
- ``point_accel_bound_mps2``: ``|p''| <= hypot(a_max + d omega_max^2, d beta_max + v_max
  omega_max)``.
- ``admitted_point_speed_bound_mps``, ``admitted_point_accel_bound_mps2``: the same bounds
  for a robot whose filter keeps it in the admitted states (below): there ``|v omega| <=
  d beta_max - a`` and ``d omega^2 <= a_max - a`` at every tick, so ``|p''| <= hypot(2 a_max
  - a, 2 d beta_max - a + a_max beta_max dt^2 / 4)`` (the last term: v and omega are linear
  over a tick, their product may bulge between two admitted ends by that much).
- ``brake_mps2``: ``a``, the braking every robot keeps in any direction: ``brake_share x
  min(a_max, d beta_max)``; the filter keeps each robot in the states whose actuator box
  holds the disc of radius ``a`` (``admitted_omega_radps``, ``admitted_speed_mps``).
- ``pair_distance_m``: ``D_s = 2 r + 2 d + margin`` between two points (each body disc is
  inside radius ``r + d`` of its point).
- ``first_sight_range_m``: the shortest range sensor with which a robot first sensed at
  its edge, closing at the two points' top speeds, still has a barrier >= 0.
- ``smallest_spacing_m``: the closest two formation neighbours can rest while their
  points keep ``D_s`` whatever their headings: ``D_s + 2 d``.
"""
from __future__ import annotations

import math


def point_speed_bound_mps(max_speed_mps: float, max_omega_radps: float, point_m: float) -> float:
    return math.hypot(max_speed_mps, point_m * max_omega_radps)


def point_accel_bound_mps2(max_speed_mps: float, max_omega_radps: float, max_accel_mps2: float,
                           max_angular_accel_radps2: float, point_m: float) -> float:
    return math.hypot(max_accel_mps2 + point_m * max_omega_radps ** 2,
                      point_m * max_angular_accel_radps2 + max_speed_mps * max_omega_radps)


def admitted_omega_bound_radps(*, max_omega_radps: float, max_accel_mps2: float, point_m: float,
                               brake_mps2: float) -> float:
    """The largest |omega| of an admitted state: the forward room ``a_max - d omega^2 >= a``."""
    return min(max_omega_radps, math.sqrt(max(0.0, (max_accel_mps2 - brake_mps2) / point_m)))


def admitted_point_speed_bound_mps(*, max_speed_mps: float, max_omega_radps: float,
                                   max_accel_mps2: float, point_m: float, brake_mps2: float) -> float:
    return math.hypot(max_speed_mps, point_m * admitted_omega_bound_radps(
        max_omega_radps=max_omega_radps, max_accel_mps2=max_accel_mps2, point_m=point_m,
        brake_mps2=brake_mps2))


def admitted_point_accel_bound_mps2(*, max_speed_mps: float, max_omega_radps: float,
                                    max_accel_mps2: float, max_angular_accel_radps2: float,
                                    point_m: float, brake_mps2: float, dt_s: float) -> float:
    """|p''| in the admitted states (module text), never above ``point_accel_bound_mps2``."""
    d, a = point_m, brake_mps2
    bulge = max_accel_mps2 * max_angular_accel_radps2 * dt_s * dt_s / 4.0
    admitted = math.hypot(2.0 * max_accel_mps2 - a, 2.0 * d * max_angular_accel_radps2 - a + bulge)
    return min(admitted, point_accel_bound_mps2(max_speed_mps, max_omega_radps, max_accel_mps2,
                                                max_angular_accel_radps2, point_m))


def brake_mps2(brake_share: float, max_accel_mps2: float, max_angular_accel_radps2: float,
               point_m: float) -> float:
    return brake_share * min(max_accel_mps2, point_m * max_angular_accel_radps2)


def pair_distance_m(radius_m: float, point_m: float, margin_m: float) -> float:
    return 2.0 * radius_m + 2.0 * point_m + margin_m


def first_sight_range_m(*, radius_m: float, point_m: float, margin_m: float, brake_share: float,
                        max_speed_mps: float, max_omega_radps: float, max_accel_mps2: float,
                        max_angular_accel_radps2: float, dt_s: float) -> float:
    """Centre-to-centre range R such that two robots first sensed within it have
    ``h = sqrt(2 (2a) (|dp| - D_s)) - closing >= 0`` at the tick they are first sensed:
    their points are ``>= R - 2 d - 2 v_max dt`` apart then (a tick's travel of both
    centres past the edge) and close at ``<= 2 x point_speed_bound``."""
    closing = 2.0 * point_speed_bound_mps(max_speed_mps, max_omega_radps, point_m)
    a = brake_mps2(brake_share, max_accel_mps2, max_angular_accel_radps2, point_m)
    return (pair_distance_m(radius_m, point_m, margin_m) + 2.0 * point_m
            + 2.0 * max_speed_mps * dt_s + closing ** 2 / (2.0 * 2.0 * a))


def smallest_spacing_m(radius_m: float, point_m: float, margin_m: float) -> float:
    return pair_distance_m(radius_m, point_m, margin_m) + 2.0 * point_m


def admitted_omega_radps(v_next_mps: float, *, max_omega_radps: float, max_accel_mps2: float,
                         max_angular_accel_radps2: float, point_m: float, brake_mps2: float,
                         dt_s: float) -> float:
    """The largest |omega| one tick on at which the actuator box still holds the braking
    disc of radius ``a``, for a speed up to ``v_next_mps`` then: the lateral room
    ``d beta_max - |v omega| >= a``, the forward room ``a_max - d omega^2 >= a``, and a
    turn rate far enough inside its limit that beta's own clip leaves ``beta_max``."""
    d, a = point_m, brake_mps2
    lateral = (d * max_angular_accel_radps2 - a) / max(abs(v_next_mps), 1e-9)
    forward = admitted_omega_bound_radps(max_omega_radps=max_omega_radps,
                                         max_accel_mps2=max_accel_mps2, point_m=d, brake_mps2=a)
    return max(0.0, min(max_omega_radps - max_angular_accel_radps2 * dt_s, forward, lateral))


def admitted_speed_mps(omega_next_radps: float, *, max_speed_mps: float, point_m: float,
                       brake_mps2: float, dt_s: float) -> float:
    """The largest |v| one tick on at which the speed clip still leaves ``a + d omega^2``
    of acceleration both ways (the forward room of the braking disc)."""
    return max(0.0, max_speed_mps - dt_s * (brake_mps2 + point_m * omega_next_radps ** 2))
