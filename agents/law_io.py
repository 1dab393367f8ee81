"""What a control law takes and gives: its input, ``Observation`` (this robot's own
``Kin``, its neighbours', dead-reckoned to the tick, and the robots its range sensor
sees now), and its output, ``Decision`` (the command and what the reports keep of it).
Law (11) builds its ``Decision`` itself (``zswarm.agents.control.law11``). The safety
filter takes the law's ``Decision`` and gives one back, with the command it lets through
and what it did (``zswarm.agents.barrier.safe_command``, the certificate as a function
after the controller). Both are built by keyword."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from zswarm.protocol.kinematics import Kin

NOT_FILTERED = -1           # a Decision's filter_code as a law gives it


@dataclass(frozen=True, kw_only=True)
class Observation:
    robot_id: int
    tick: int
    t_s: float
    dt_s: float
    own: Kin
    neighbours: dict[int, Kin]            # {robot id: Kin}, dead-reckoned to this tick
    # {robot id: Kin} every other robot its range sensor sees now (those the world lost too)
    near: dict[int, Kin] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Decision:
    """A law's command (alpha, beta) and its diagnostics: the force F it acted on, law
    (11)'s phi, phi' and heading error, whether heading tracking was fully on (``active``),
    the law's mode and blend weight, and this robot's share of W (eq. 12); once through the
    safety filter, what it did (``filter_code``: ``NOT_FILTERED`` from a law, else
    zswarm.agents.barrier's UNCHANGED, CHANGED or RELAXED) and the smallest barrier value
    h over its constraints (``barrier_min_mps``, inf: none)."""
    alpha_mps2: float
    beta_radps2: float
    force: tuple[Any, ...] = (0.0, 0.0)
    phi_rad: float = 0.0
    phi_dot_radps: float = 0.0
    e_rad: float = 0.0
    active: bool = False
    mode: str = ""
    weight: float = 0.0
    lyapunov_share: float = 0.0
    filter_code: int = NOT_FILTERED
    barrier_min_mps: float = math.inf
