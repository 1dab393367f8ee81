"""zswarm's Python API: load a scenario, run it, open a run's files as data frames, sweep.

    import zswarm
    sc = zswarm.load_scenario("scenarios/paper_potential.toml", ["max_time_s=20"])
    run = zswarm.run(sc, out="runs/study")             # the real multi-process swarm
    run.summary["arrived"], run.trajectory().groupby("robot_id").x_m.last()

Data frames are pandas (``pandas.DataFrame``): what notebooks, matplotlib and seaborn take
without a conversion; the frames of one run are small enough (a million rows for a long
100-robot run) that pandas' speed is not what limits a study. The trajectory is read from
``trajectory.parquet`` (typed columns, read in one call) when the run wrote it, else from
``trajectory.csv``.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from typing import Mapping, Sequence

from zswarm.protocol import scenario as scn

ScenarioError = scn.ScenarioError


class RunError(RuntimeError):
    """A run that could not start or whose directory holds no run."""


def check_law(sc: dict) -> None:
    """The law's name: ours, or a user's module that can be found (its code is not run
    here); ScenarioError otherwise."""
    from zswarm.agents.laws import LawError, check_name
    try:
        check_name(sc["formation"]["law"])
    except LawError as exc:
        raise scn.ScenarioError(str(exc)) from None


def load_scenario(path: str, overrides: Sequence[str] = (), seed: int | None = None) -> dict:
    """A scenario file, with ``--set``-style overrides ("key=value") and a seed, validated:
    the resolved scenario table that ``run`` takes. ScenarioError names a bad key.
    (The API changes nothing in the calling process: no signal handler, no matplotlib
    state; the command line does that in its own main.)"""
    sc = scn.load(path, list(overrides), seed)
    check_law(sc)
    return sc


@dataclass(frozen=True)
class Run:
    """A run directory: its summary, events and tables."""
    path: str

    @property
    def summary(self) -> dict:
        return _read_json(os.path.join(self.path, "summary.json"))

    @property
    def status(self) -> str:
        return self.summary.get("status", "?")

    @property
    def events(self) -> list[dict]:
        return list(self.summary.get("events", []))

    @property
    def scenario(self) -> dict:
        return scn.load(os.path.join(self.path, "scenario.toml"))

    def trajectory(self):
        """One row per tick per robot: tick, t_s, robot_id, x_m, y_m, theta_rad, v_mps,
        omega_radps, alpha, beta (the command applied at that tick)."""
        import pandas as pd
        parquet = os.path.join(self.path, "trajectory.parquet")
        if os.path.exists(parquet):
            return pd.read_parquet(parquet)
        return pd.read_csv(self._file("trajectory.csv"))

    def diagnostics(self):
        """One row per tick per robot, what its law reported: force, phi, e, mode, weight."""
        import pandas as pd
        return pd.read_csv(self._file("diagnostics.csv"))

    def links(self):
        """One row per directed link (src -> dst) with its counters and pose ages."""
        import pandas as pd
        rows = []
        for key, v in self.summary.get("links", {}).items():
            src, _, dst = key.partition("->")
            rows.append({"src": int(src), "dst": int(dst), **v})
        return pd.DataFrame(rows, columns=None if rows else ["src", "dst"])

    def _file(self, name: str) -> str:
        path = os.path.join(self.path, name)
        if not os.path.exists(path):
            raise RunError(f"{self.path}: no {name} (not a run directory, or the run never started)")
        return path


def open_run(path: str) -> Run:
    """A run directory written by ``zswarm run`` (or ``run`` here, or a sweep's run)."""
    run = Run(os.path.abspath(path))
    if not os.path.exists(os.path.join(run.path, "summary.json")):
        raise RunError(f"{run.path}: no summary.json (not a run directory, or the run is still going)")
    return run


def run(scenario: Mapping | str, out: str | None = None, *, overrides: Sequence[str] = (),
        seed: int | None = None, in_process: bool = False, replay: bool = True,
        overwrite: bool = False, quiet: bool = True, closed: bool = True,
        view_url: str | None = None) -> Run:
    """Run a scenario (a table from ``load_scenario``, or a file path with ``overrides`` and
    ``seed``) and return its ``Run``.

    By default the real swarm: a world process and one process per robot over Zenoh on
    loopback, as ``zswarm run`` starts them. ``in_process=True`` steps the same world and
    robot cores in this process (no Zenoh, no replay): the same trajectory bytes as a
    lockstep run, for quick studies. ``out`` defaults to a new temporary directory;
    an ``out`` that holds files is refused unless ``overwrite``. ``quiet`` (default) prints
    nothing; ``quiet=False`` shows the progress line and readiness as ``zswarm run`` does.
    ``view_url`` (a rerun viewer's or gRPC server's, e.g. "rerun+http://HOST:9876/proxy")
    streams the run there live as well; the files are the same either way.
    A run that failed still returns its ``Run``: see ``run.status`` and
    ``run.summary["reason"]``."""
    from zswarm import rundir
    sc = scenario if not isinstance(scenario, str) else load_scenario(scenario, overrides, seed)
    if not isinstance(scenario, str) and (overrides or seed is not None):
        raise ValueError("overrides and seed go with a scenario file; a loaded scenario has them")
    sc = scn.validate(dict(sc))
    if view_url is not None:
        from zswarm.world.live import check_url
        view_url = check_url(view_url)         # ValueError before anything is made
        if in_process or not replay:
            raise ValueError("view_url goes with a real run that writes its replay")
    if out is None:
        out = tempfile.mkdtemp(prefix=f"zswarm-{sc['name']}-")
    try:
        run_dir = rundir.prepare(out, overwrite)
    except rundir.RunDirError as exc:
        raise RunError(str(exc)) from None
    if in_process:
        from zswarm import centralized
        centralized.write_run(sc, run_dir)
    else:
        from zswarm import launcher
        launcher.run(sc, run_dir, replay=replay, quiet=quiet, silent=quiet,
                     command="zswarm.run(...)", closed=closed, view_url=view_url)
    return open_run(run_dir)


def sweep(sweep_file: str, out: str, *, parallel: int | None = None):
    """A sweep file's grid of runs (``zswarm sweep``), resumed if ``out`` holds some of them;
    returns its results as a data frame (one row per run)."""
    import pandas as pd
    from zswarm import sweeps
    code = sweeps.main(sweep_file, out, parallel)
    if code != 0:
        raise RunError(f"sweep {sweep_file} stopped (exit status {code}); run it again to resume")
    return pd.read_csv(os.path.join(out, "results.csv"))


def _read_json(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise RunError(f"{path}: not found") from None
