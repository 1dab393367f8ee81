"""The world's measure of a run's lies (``[[attacks]]``, zswarm.protocol.attacks): each
attacking robot's claimed pose, decoded on the world's router as it passes, against its true
state at the claim's tick; and the honest robots' closest approach to the attacker's real
body while it lies. A part of the world's shell with its own state; no I/O of its own.

What it does not do yet: tell who among the honest robots noticed (``safety.trust`` is
not built), so the summary reports the harm as measured, with no defence."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from zswarm.protocol.attacks import Attack


@dataclass(slots=True)
class _Harm:
    """What one attack did so far."""
    claims: int = 0
    error_max_m: float = 0.0
    error_sum_m: float = 0.0
    closest_m: float = math.inf
    closest_robot: int | None = None
    closest_t_s: float | None = None


class LieWatch:
    def __init__(self, attacks: tuple[Attack, ...], ids: list[int], radius_m: float) -> None:
        self.attacks = attacks
        self.ids = list(ids)
        self.radius_m = radius_m
        self.liars = {a.robot for a in attacks}
        self.lock = threading.Lock()
        self.claims: dict[int, dict[int, tuple[float, float]]] = {r: {} for r in self.liars}
        self.harm = [_Harm() for _ in attacks]

    def on_claim(self, robot: int, tick: int, x_m: float, y_m: float) -> None:
        """A liar's pose as it passed the world's router (Zenoh's thread)."""
        with self.lock:
            box = self.claims.get(robot)
            if box is not None and len(box) < 4096:
                box[tick] = (x_m, y_m)

    def observe(self, tick: int, t_s: float, state: np.ndarray, live: set[int]) -> None:
        """The true state of ``tick`` (rows in ``ids`` order): the claims of that tick
        against it, and the honest robots' distance to each liar's real body."""
        with self.lock:
            claimed = {r: box.pop(tick, None) for r, box in self.claims.items()}
            for box in self.claims.values():       # what can no longer be matched
                for old in [k for k in box if k < tick]:
                    del box[old]
        for a, h in zip(self.attacks, self.harm, strict=True):
            if not a.on(t_s) or a.robot not in live:
                continue
            k = self.ids.index(a.robot)
            x, y = float(state[k, 0]), float(state[k, 1])
            claim = claimed.get(a.robot)
            if claim is not None:
                err = math.hypot(claim[0] - x, claim[1] - y)
                h.claims += 1
                h.error_sum_m += err
                h.error_max_m = max(h.error_max_m, err)
            for j, rid in enumerate(self.ids):
                if rid == a.robot or rid in self.liars or rid not in live:
                    continue
                d = math.hypot(float(state[j, 0]) - x, float(state[j, 1]) - y)
                if d < h.closest_m:
                    h.closest_m, h.closest_robot, h.closest_t_s = d, rid, t_s

    def summary(self) -> list[dict[str, Any]]:
        out = []
        for a, h in zip(self.attacks, self.harm, strict=True):
            n = h.claims
            closest = None if math.isinf(h.closest_m) else h.closest_m
            out.append({**a.as_dict(), "claims_seen": n,
                        "claim_error_m_max": round(h.error_max_m, 6) if n else None,
                        "claim_error_m_mean": round(h.error_sum_m / n, 6) if n else None,
                        "honest_closest_m": None if closest is None else round(closest, 6),
                        "honest_closest_clearance_m": (None if closest is None else
                                                       round(closest - 2 * self.radius_m, 6)),
                        "honest_closest_robot": h.closest_robot,
                        "honest_closest_t_s": h.closest_t_s,
                        "detected_by": None})       # safety.trust is not built yet
        return out
