"""Cross-checks of what a neighbour claims (``safety.trust = "check"``): pure maths, no I/O.

A claim is a neighbour's pose as this robot holds it. Two checks, each a bound that an
honest robot cannot break, so neither can raise a false alarm under delay or loss:

- ``range-sensor``: the range sensor sees the neighbour now. Its claim dead-reckoned by its
  age must put the neighbour's point (``safety.point_m`` ahead of its centre) within
  ``E(age)`` of where the sensor sees that point, ``E`` the bound of
  ``zswarm.agents.barrier.pose_error`` on the actuator limits (a robot inside its limits
  cannot leave it, whatever it does; the world's physics keeps every robot inside them).
- ``motion-limits``: two claims of one neighbour, ticks apart: the later one's point must be
  within ``E(gap)`` of the earlier one's dead-reckoned by the gap.

Both add ``slack_m``: twelve standard deviations of the links' emulated pose noise on
position (and on the point, of heading times ``point_m``), and a micrometre for rounding;
noise is Gaussian, so a false alarm there is possible, at a chance under 1e-30 a check.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

from zswarm.agents import barrier
from zswarm.agents.laws import Kin, dead_reckon
from zswarm.protocol.attacks import MOTION_LIMITS as MOTION_LIMITS  # the checks' codes
from zswarm.protocol.attacks import RANGE_SENSOR as RANGE_SENSOR
from zswarm.protocol.config import Limits, LinkFaults, RobotConfig, Safety


def slack_m(faults: LinkFaults | None, point_m: float) -> float:
    """The noise allowance of one check on a link with ``faults``."""
    if faults is None:
        return 1e-6
    return 1e-6 + 12.0 * (float(faults.noise_position_m) + point_m * float(faults.noise_heading_rad))


def _beyond_m(claim: Kin, age_s: float, x_m: float, y_m: float, theta_rad: float, *,
              safety: Safety, limits: Limits) -> float:
    """How far the point of a robot at (x_m, y_m, theta_rad) lies beyond ``E(age_s)`` of the
    point of ``claim`` dead-reckoned by ``age_s`` (> 0: no robot inside its limits could)."""
    k = dead_reckon(claim, age_s)
    e = barrier.pose_error(age_s, claim.v_mps, claim.omega_radps, safety=safety, limits=limits,
                           admitted=False)[0]
    d = safety.point_m
    return math.dist((k.x_m + d * math.cos(k.theta_rad), k.y_m + d * math.sin(k.theta_rad)),
                     (x_m + d * math.cos(theta_rad), y_m + d * math.sin(theta_rad))) - e


def sensor_contradicts(claim: Kin, age_s: float, seen: Kin, *, safety: Safety,
                       limits: Limits, slack: float) -> bool:
    """Whether ``claim``, ``age_s`` old, cannot be the robot the sensor sees now."""
    return _beyond_m(claim, age_s, seen.x_m, seen.y_m, seen.theta_rad,
                     safety=safety, limits=limits) > slack


def motion_contradicts(before: Kin, after: Kin, dt_s: float, *, safety: Safety, limits: Limits,
                       slack: float) -> bool:
    """Whether ``after`` cannot follow ``before`` for a robot inside its limits (both
    claims carry the links' noise: twice the slack)."""
    gap_s = (after.tick - before.tick) * dt_s
    if gap_s <= 0:
        return False
    return _beyond_m(before, gap_s, after.x_m, after.y_m, after.theta_rad,
                     safety=safety, limits=limits) > 2 * slack


class Trust:
    """One robot's cross-checks of its neighbours over a run: the last claim of each it
    checked, the ones it caught lying (for the rest of the run) and its suspicions since its
    last report, as (suspect, tick, check) triples (``Report.suspects``)."""

    def __init__(self, config: RobotConfig) -> None:
        self.config = config
        self.flagged: dict[int, tuple[int, int]] = {}        # caught: (tick, check)
        self.checked: dict[int, Kin] = dict(config.starts)   # each one's last claim checked
        self.suspects: list[int] = []

    def check(self, tick: int, known: Mapping[int, Kin], sensed: Mapping[int, Kin],
              lost: set[int]) -> bool:
        """Each neighbour's claim held at ``tick`` (``known``) against its last one and the
        range sensor (``sensed``); whether it caught one more lying."""
        config = self.config
        limits, safety, dt = config.limits, config.safety, config.dt_s
        caught = False
        for j, k in known.items():
            if j in self.flagged or j in lost:
                continue
            slack = slack_m(config.link_faults.get(j), safety.point_m)
            check = 0
            before = self.checked.get(j)
            if before is not None and k.tick > before.tick and motion_contradicts(
                    before, k, dt, safety=safety, limits=limits, slack=slack):
                check = MOTION_LIMITS
            self.checked[j] = k
            seen = sensed.get(j)          # (a realtime claim may be of a later tick than the sensor's)
            if not check and seen is not None and k.tick <= tick and sensor_contradicts(
                    k, (tick - k.tick) * dt, seen, safety=safety, limits=limits, slack=slack):
                check = RANGE_SENSOR
            if check:
                self.flagged[j] = (tick, check)
                self.suspects += (j, tick, check)
                caught = True
        return caught
