"""One robot-kinematics record, shared by the world's state arrays, the state and pose
messages and a law's input: every conversion goes by field name.

``Kin`` is a frozen msgspec Struct, built by keyword only and not tracked by the garbage
collector (it holds numbers only): x_m, y_m [m], theta_rad [rad], v_mps [m/s],
omega_radps [rad/s], the tick it was taken at, and, where the safety filter reads it, how
old the pose it was reckoned from is (``age_s``). A robot builds some thirty a tick (its
neighbours' poses dead-reckoned, the sensed robots, its own state); a Struct is built in
a sixth of a named tuple's time (0.11 against 0.72 us, measured here). The same record
goes from the estimator to the law and to the filter; the estimator's inbox holds each
pose as a ``Held`` (the ``Kin`` and when it may be used). The world's state arrays hold the
same five numbers per row in the order of ``STATE_FIELDS`` (zswarm.world.physics indexes
them by these names too).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import msgspec

STATE_FIELDS = ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps")


class Kin(msgspec.Struct, frozen=True, kw_only=True, gc=False):
    """A robot's kinematic state as a law sees it (own odometry or a neighbour's pose)."""
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    tick: int = 0
    age_s: float = 0.0      # where it is used: how old the pose it was reckoned from is (0: sensed now)

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x_m, self.y_m)

    @property
    def velocity(self) -> tuple[float, float]:
        return (self.v_mps * math.cos(self.theta_rad), self.v_mps * math.sin(self.theta_rad))

    @classmethod
    def of(cls, msg: Any) -> Kin:
        """From a RobotState or Pose message (or anything with the same field names)."""
        return cls(x_m=msg.x_m, y_m=msg.y_m, theta_rad=msg.theta_rad, v_mps=msg.v_mps,
                   omega_radps=msg.omega_radps, tick=msg.tick)

    @classmethod
    def of_row(cls, row: Sequence[float], tick: int = 0) -> Kin:
        """From a row of the world's state array (``STATE_FIELDS`` order)."""
        x, y, th, v, w = row
        return cls(x_m=float(x), y_m=float(y), theta_rad=float(th), v_mps=float(v),
                   omega_radps=float(w), tick=tick)

    def fields(self) -> dict[str, Any]:
        """The five state fields by name (for a message built by keyword)."""
        return {"x_m": self.x_m, "y_m": self.y_m, "theta_rad": self.theta_rad,
                "v_mps": self.v_mps, "omega_radps": self.omega_radps}

    def aged(self, age_s: float) -> Kin:
        """The same kinematics, reckoned from a pose ``age_s`` old."""
        return msgspec.structs.replace(self, age_s=age_s)


class Held(msgspec.Struct, frozen=True, kw_only=True, gc=False):
    """A neighbour's pose as a robot's inbox holds it (zswarm.agents.core): its ``Kin``,
    when it may be used (``usable``: the tick, or in realtime the wall time in ns) and
    its publisher's stamp (ns since the epoch, 0: not stamped)."""
    kin: Kin
    usable: int
    stamp_ns: int = 0
