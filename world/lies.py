"""The world's measure of a run's lies (``[[attacks]]``, zswarm.protocol.attacks): each
attacking robot's claimed pose, decoded on the world's router as it passes, against its true
state at the claim's tick; and the honest robots' closest approach to the attacker's real
body while it lies. A part of the world's shell with its own state; no I/O of its own.

``judge`` reads what the robots caught (``safety.trust = "check"``, zswarm.agents.trust;
each robot's reports carry its suspicions): who detected each attack and when, and every
suspicion of a robot that was not lying then, a false alarm."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from zswarm.protocol.attacks import CHECKS, Attack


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
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        self.radius_m = radius_m
        self.liars = {a.robot for a in attacks}
        self.claims: dict[int, dict[int, tuple[float, float]]] = {r: {} for r in self.liars}
        self.harm = [_Harm() for _ in attacks]
        self.errors: dict[tuple[int, int], float] = {}   # (tick, liar): claimed minus true, m

    def on_claim(self, robot: int, tick: int, x_m: float, y_m: float) -> None:
        """A liar's pose as it passed the world's router (read from its ring by the world's
        main thread before the tick's step: zswarm.world.poses)."""
        box = self.claims.get(robot)
        if box is not None and len(box) < 4096:
            box[tick] = (x_m, y_m)

    def observe(self, tick: int, t_s: float, state: np.ndarray, live: set[int]) -> None:
        """The true state of ``tick`` (rows in ``ids`` order): the claims of that tick
        against it, and the honest robots' distance to each liar's real body."""
        claimed = {r: box.pop(tick, None) for r, box in self.claims.items()}
        for box in self.claims.values():           # what can no longer be matched
            for old in [k for k in box if k < tick]:
                del box[old]
        for a, h in zip(self.attacks, self.harm, strict=True):
            if not a.on(t_s) or a.robot not in live:
                continue
            k = self.index[a.robot]
            x, y = float(state[k, 0]), float(state[k, 1])
            claim = claimed.get(a.robot)
            if claim is not None:
                err = math.hypot(claim[0] - x, claim[1] - y)
                self.errors[(tick, a.robot)] = err
                h.claims += 1
                h.error_sum_m += err
                h.error_max_m = max(h.error_max_m, err)
            for j, rid in enumerate(self.ids):
                if rid == a.robot or rid in self.liars or rid not in live:
                    continue
                d = math.hypot(float(state[j, 0]) - x, float(state[j, 1]) - y)
                if d < h.closest_m:
                    h.closest_m, h.closest_robot, h.closest_t_s = d, rid, t_s

    def claim_errors(self, ticks: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The claimed-minus-true distance of each diagnostics row (``ticks``, ``ids``), and
        the rows without one (an honest robot, a liar not lying or whose claim was not
        seen); the errors of those ticks and earlier are then let go."""
        errors = self.errors
        values = np.array([errors.get((int(t), int(r)), math.nan) for t, r in zip(ticks, ids, strict=True)])
        if len(ticks):
            last = int(ticks.max())
            for key in [k for k in errors if k[0] <= last]:
                del errors[key]
        return np.nan_to_num(values), np.isnan(values)

    def summary(self, detected: list[list[dict[str, Any]]] | None = None) -> list[dict[str, Any]]:
        """Each attack's harm; ``detected``: each attack's detections (``judge``)."""
        out: list[dict[str, Any]] = []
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
                        "detected_by": None if detected is None else detected[len(out)]})
        return out


def judge(suspicions: list[tuple[int, int, int, int]], attacks: tuple[Attack, ...],
          dt_s: float) -> tuple[list[list[dict[str, Any]]], dict[str, int], list[dict[str, Any]]]:
    """The robots' suspicions (observer, suspect, tick, check) against the run's attacks:
    each attack's detections (each observer's first, in tick order), the false alarms by
    observer (a suspect that was not lying at that tick), and every suspicion as a row."""
    detected: list[list[dict[str, Any]]] = [[] for _ in attacks]
    false_alarms: dict[str, int] = {}
    rows = []
    for observer, suspect, tick, check in sorted(suspicions, key=lambda s: (s[2], s[0], s[1])):
        t_s = tick * dt_s
        row = {"observer": observer, "suspect": suspect, "tick": tick, "t_s": round(t_s, 9),
               "check": CHECKS.get(check, str(check))}
        rows.append(row)
        # the attack it caught: the suspect's, begun by then (a claim is judged a tick or
        # more after it was made, so one made before end_s may be caught after it)
        hit = [i for i, a in enumerate(attacks) if a.robot == suspect and a.start_s <= t_s + 1e-9]
        if not hit:
            false_alarms[str(observer)] = false_alarms.get(str(observer), 0) + 1
            continue
        seen = detected[hit[-1]]
        if all(d["observer"] != observer for d in seen):
            seen.append({"observer": observer, "tick": tick, "t_s": row["t_s"], "check": row["check"],
                         "after_start_s": round(t_s - attacks[hit[-1]].start_s, 9)})
    return detected, false_alarms, rows


def summary_fields(watch: LieWatch | None, suspicions: list[tuple[int, int, int, int]],
                   attacks: tuple[Attack, ...], dt_s: float) -> dict[str, Any]:
    """summary.json's ``attacks``, ``lie_suspicions`` and ``false_alarms`` (the world
    process and the in-process reference write the same)."""
    detected, false_alarms, rows = judge(suspicions, attacks, dt_s)
    return {"attacks": watch.summary(detected) if watch else [], "lie_suspicions": rows,
            "false_alarms": false_alarms}
