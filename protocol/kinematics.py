"""One robot-kinematics record, from the wire to the safety filter: every conversion goes
by field name.

``Kin`` is a frozen msgspec Struct, built by keyword only and not tracked by the garbage
collector (it holds numbers only): x_m, y_m [m], theta_rad [rad], v_mps [m/s],
omega_radps [rad/s], the tick it was taken at, and, where the safety filter reads it, how
old the pose it was reckoned from is (``age_s``). The state and pose messages embed it
(``RobotState.kin``, ``Pose.kin``, zswarm.protocol.messages) and it goes on the wire as
an array in that field order (array-like: an unstamped pose is 106 bytes, against 133
with the fields named), checked as every wire field is (finite floats, bounded ints).
The estimator keeps a neighbour's pose as it was decoded (zswarm.agents.core: its inbox
holds the ``Pose`` itself, when it may be used beside it), dead-reckons its ``Kin``, and
the law and the filter read that. A robot builds some thirty a tick; a Struct is built
in a sixth of a named tuple's time (0.11 against 0.72 us, measured here). The world's
state arrays hold the same five numbers per row in the order of ``STATE_FIELDS``
(zswarm.world.physics indexes them by these names too).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import msgspec

# the wire's field types with their bounds: finite floats (NaN fails every bound) and ints
# within +-2**62 (zswarm.protocol.messages uses the same)
BIG = 1.7976931348623157e308
F = Annotated[float, msgspec.Meta(ge=-BIG, le=BIG)]
Int = Annotated[int, msgspec.Meta(gt=-(2**62), lt=2**62)]

STATE_FIELDS = ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps")


class Kin(msgspec.Struct, frozen=True, kw_only=True, gc=False, array_like=True):
    """A robot's kinematic state as a law sees it (own odometry or a neighbour's pose)."""
    x_m: F
    y_m: F
    theta_rad: F
    v_mps: F
    omega_radps: F
    tick: Int = 0
    age_s: F = 0.0          # where it is used: how old the pose it was reckoned from is (0: sensed now)

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x_m, self.y_m)

    @property
    def velocity(self) -> tuple[float, float]:
        return (self.v_mps * math.cos(self.theta_rad), self.v_mps * math.sin(self.theta_rad))

    @classmethod
    def of_row(cls, row: Sequence[float], tick: int = 0) -> Kin:
        """From a row of the world's state array (``STATE_FIELDS`` order)."""
        x, y, th, v, w = row
        return cls(x_m=float(x), y_m=float(y), theta_rad=float(th), v_mps=float(v),
                   omega_radps=float(w), tick=tick)

    def aged(self, age_s: float) -> Kin:
        """The same kinematics, reckoned from a pose ``age_s`` old."""
        return msgspec.structs.replace(self, age_s=age_s)

