"""Motion quality of each robot over a run, pure bookkeeping: how far it drove, how often it
drove backwards, and its largest jerk. Nothing in the paper's figures shows a reversal or
a loop; these figures do."""
from __future__ import annotations

from typing import Any

import numpy as np

from zswarm.world.physics import V, X, Y

REVERSE_MPS = -0.01      # slower than this backwards counts as driving in reverse


class Motion:
    def __init__(self, ids: list[int], dt_s: float) -> None:
        self.ids = list(ids)
        self.dt_s = dt_s
        n = len(self.ids)
        self.path_m = np.zeros(n)
        self.reversing = np.zeros(n, dtype=bool)
        self.reversals = np.zeros(n, dtype=np.int64)
        self.min_speed_mps = np.zeros(n)
        self.max_jerk_mps3 = np.zeros(n)
        self.last_alpha: np.ndarray | None = None

    def observe(self, before: np.ndarray, after: np.ndarray, alpha: np.ndarray) -> None:
        """One step from state ``before`` to ``after`` under the applied accelerations."""
        self.path_m += np.hypot(after[:, X] - before[:, X], after[:, Y] - before[:, Y])
        back = after[:, V] < REVERSE_MPS
        self.reversals += back & ~self.reversing          # an episode begins
        self.reversing = back
        self.min_speed_mps = np.minimum(self.min_speed_mps, after[:, V])
        if self.last_alpha is not None:
            jerk = np.abs(alpha - self.last_alpha) / self.dt_s
            self.max_jerk_mps3 = np.maximum(self.max_jerk_mps3, jerk)
        self.last_alpha = np.array(alpha, dtype=float)

    def summary(self) -> dict[str, Any]:
        def by_robot(values: np.ndarray, kind: type = float) -> dict[str, Any]:
            return {str(rid): kind(v) for rid, v in zip(self.ids, values, strict=False)}
        return {"path_length_m": by_robot(self.path_m),
                "reversals": by_robot(self.reversals, int),
                "min_speed_mps": by_robot(self.min_speed_mps),
                "max_jerk_mps3": by_robot(self.max_jerk_mps3)}
