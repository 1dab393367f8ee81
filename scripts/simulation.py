"""A run stepped in this process, from a notebook: ``zswarm.Simulation``.

    sim = zswarm.Simulation("scenarios/paper_potential.toml")
    sim.step(100)                 # 100 lockstep ticks of the world and every robot
    sim.poses()                   # a data frame, one row per robot
    sim.step(n=None)              # on to the end (arrival, a stall or the time limit)
    sim.summary()["arrival_time_s"], sim.run().trajectory()

The world and robot cores are the ones a real run's processes hold, stepped with the
lockstep rule of ``zswarm.centralized`` (the reference a distributed run equals): a
simulation stepped to its end leaves the run directory ``zswarm.run(...,
in_process=True)`` leaves, byte for byte, however its steps were cut.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from zswarm.centralized import Stepper

POSE_COLUMNS = ("robot_id", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "live")


class Simulation:
    """The world and every robot of a scenario in this process, stepped when asked.

    ``scenario``: a table from ``zswarm.load_scenario`` or a file path (with ``overrides``
    and ``seed``). ``out``: the run directory it writes (a new temporary one by default;
    one that holds files only with ``overwrite``)."""

    def __init__(self, scenario: Mapping[str, Any] | str, out: str | None = None, *,
                 overrides: Sequence[str] = (), seed: int | None = None,
                 overwrite: bool = False) -> None:
        from zswarm.api import prepare_out, resolve
        sc = resolve(scenario, overrides, seed)
        self.path = prepare_out(sc, out, overwrite)
        self._stepper = Stepper(sc, self.path)

    @property
    def done(self) -> bool:
        """The run has ended: arrived, stalled or out of time (its files are written)."""
        return self._stepper.ended is not None

    @property
    def tick(self) -> int:
        """The next tick to step (the number of ticks stepped so far)."""
        return self._stepper.ref.world.tick

    @property
    def t_s(self) -> float:
        """Simulated time, seconds."""
        return float(self._stepper.ref.world.t_s)

    def step(self, n: int | None = 1) -> int:
        """Step ``n`` lockstep ticks (``None``: to the end), fewer if the run ends first;
        returns how many were stepped (0 once ``done``)."""
        if n is not None and (type(n) is not int or n < 0):
            raise ValueError(f"n: expected a count >= 0 or None, got {n!r}")
        try:
            return self._stepper.step(n)
        except BaseException:
            self._stepper.close()             # what was written stays whole
            raise

    def poses(self):
        """One row per robot, now: robot_id, x_m, y_m, theta_rad, v_mps, omega_radps and
        whether it is live."""
        import pandas as pd
        world = self._stepper.ref.world
        rows = [(rid, *map(float, world.state[k]), rid in world.live) for k, rid in enumerate(world.ids)]
        return pd.DataFrame(rows, columns=list(POSE_COLUMNS))

    def summary(self) -> dict:
        """What summary.json holds (its figures so far, status ``running``, until ``done``)."""
        return self._stepper.summary()

    def run(self):
        """Step to the end and return the ``zswarm.Run`` of the directory it wrote."""
        from zswarm.api import open_run
        self.step(None)
        return open_run(self.path)

    def __repr__(self) -> str:
        state = self.summary()["status"] if self.done else f"tick {self.tick}"
        return f"Simulation({self._stepper.sc['name']!r}, {state}, {self.path!r})"
