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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from zswarm.protocol import scenario as scn

ScenarioError = scn.ScenarioError


class RunError(RuntimeError):
    """A run that could not start or whose directory holds no run."""


def check_law(sc: dict) -> None:
    """The law's name: ours, or a user's module that can be found (its code is not run
    here); ScenarioError otherwise."""
    from zswarm.agents.laws import LawError
    from zswarm.agents.registry import check_name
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
        """One row per directed link (src -> dst) with its counters and pose ages, its
        drops by cause as ``dropped_<cause>`` (zswarm.protocol.links.faults.CAUSES)."""
        import pandas as pd
        rows = []
        for key, v in self.summary.get("links", {}).items():
            src, _, dst = key.partition("->")
            by = v.get("dropped_by") or {}
            rows.append({"src": int(src), "dst": int(dst),
                         **{k: x for k, x in v.items() if k != "dropped_by"},
                         **{f"dropped_{c}": n for c, n in by.items()}})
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


def resolve(scenario: Mapping | str | os.PathLike, overrides: Sequence[str] = (),
            seed: int | None = None) -> dict:
    """The validated scenario table of a loaded scenario or a file (with its overrides and
    seed: those go with a file only)."""
    if isinstance(scenario, (str, os.PathLike)):
        return load_scenario(os.fspath(scenario), overrides, seed)
    if overrides or seed is not None:
        raise ValueError("overrides and seed go with a scenario file; a loaded scenario has them")
    return scn.validate(dict(scenario))


def prepare_out(sc: Mapping, out: str | os.PathLike | None, overwrite: bool) -> str:
    """The run directory ``out`` made ready (a new temporary one for None); RunError when
    one that holds files is in the way and ``overwrite`` is not given."""
    from zswarm.launching import rundir
    if out is None:
        out = tempfile.mkdtemp(prefix=f"zswarm-{sc['name']}-")
    try:
        return rundir.prepare(os.fspath(out), overwrite)
    except rundir.RunDirError as exc:
        raise RunError(str(exc)) from None


def _scenario_file(scenario: Mapping | str | os.PathLike, out: str) -> str:
    """A file the sweep's or margin's runs start from: the file given, or the loaded
    scenario written into ``out`` (``base.toml``)."""
    if isinstance(scenario, (str, os.PathLike)):
        load_scenario(os.fspath(scenario))                 # a bad file: one line, nothing run
        return os.path.abspath(scenario)
    from zswarm.world.record import write_atomic
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "base.toml")
    write_atomic(path, scn.dumps(scn.validate(dict(scenario))))
    return path


def run(scenario: Mapping | str, out: str | None = None, *, overrides: Sequence[str] = (),
        seed: int | None = None, in_process: bool = False, replay: bool = True,
        overwrite: bool = False, quiet: bool = True, closed: bool = True,
        view_url: str | None = None, mcap: bool = True) -> Run:
    """Run a scenario (a table from ``load_scenario``, or a file path with ``overrides`` and
    ``seed``) and return its ``Run``.

    By default the real swarm: a world process and one process per robot over Zenoh on
    loopback, as ``zswarm run`` starts them. ``in_process=True`` steps the same world and
    robot cores in this process (no Zenoh, no replay): the same trajectory bytes as a
    lockstep run, for quick studies. ``out`` defaults to a new temporary directory;
    an ``out`` that holds files is refused unless ``overwrite``. ``quiet`` (default) prints
    nothing; ``quiet=False`` shows the progress line and readiness as ``zswarm run`` does.
    ``view_url`` (a rerun viewer's or gRPC server's, e.g. "rerun+http://HOST:9876/proxy")
    streams the run there live as well; the files are the same either way. ``mcap``: a
    real run also writes run.mcap (Foxglove, ROS 2 tools; ``zswarm export`` for others).
    A run that failed still returns its ``Run``: see ``run.status`` and
    ``run.summary["reason"]``."""
    sc = resolve(scenario, overrides, seed)
    if view_url is not None:
        from zswarm.world.live import check_url
        view_url = check_url(view_url)         # ValueError before anything is made
        if in_process or not replay:
            raise ValueError("view_url goes with a real run that writes its replay")
    run_dir = prepare_out(sc, out, overwrite)
    if in_process:
        from zswarm import centralized
        centralized.write_run(sc, run_dir)
    else:
        from zswarm.launching import launcher
        code, _ = launcher.run(sc, run_dir, replay=replay, quiet=quiet, silent=quiet,
                               command="zswarm.run(...)", closed=closed, view_url=view_url)
        if code in (0, 130) and mcap:
            from zswarm.views import after_run
            after_run(run_dir, figures=None, mcap=True)
    return open_run(run_dir)


def sweep(scenario: Mapping | str | os.PathLike, grid: Mapping[str, Sequence] | None = None, *,
          seeds: int | Sequence[int] = 1, jobs: int | None = None, out: str | None = None,
          overrides: Sequence[str] = (), scheduler: str | None = None, collect: bool = False,
          progress: bool = False):
    """A grid of runs: every combination of ``grid``'s values (scenario key -> values) for
    each seed (a count 1..n or a list), ``jobs`` at a time (default: the machine's cores), each
    a real ``zswarm run``; returns a data frame, one row per run (its cell, seed, status and
    metrics). ``out`` (a temporary directory by default) gets the runs, results.csv,
    aggregate.csv (per cell: means and 95 % intervals) and plots/; a sweep run again into the
    same ``out`` runs only what did not complete. ``scheduler``: the runs are tasks on that
    Dask cluster. ``scenario`` may also be a sweep file (``zswarm sweep``'s), without ``grid``.

        zswarm.sweep("scenarios/paper_potential.toml", grid={"network.loss": [0.0, 0.1]},
                     seeds=3, jobs=2, out="sweeps/loss")
    """
    import pandas as pd

    from zswarm.experiments import sweeps
    if out is None:
        out = tempfile.mkdtemp(prefix="zswarm-sweep-")
    out = os.path.abspath(out)
    try:
        is_file = isinstance(scenario, (str, os.PathLike))
        if grid is None and is_file and sweeps.is_sweep_file(os.fspath(scenario)):
            sw = sweeps.load_sweep(os.fspath(scenario))
        else:
            base = _scenario_file(scenario, out)
            seed_list = seeds if type(seeds) is int else list(seeds)
            sw = sweeps.spec(base, {k: list(v) for k, v in (grid or {}).items()}, seed_list,
                             list(overrides), jobs or max(1, os.cpu_count() or 2))
    except sweeps.SweepError as exc:
        raise ScenarioError(str(exc)) from None
    code, _ = sweeps.execute(sw, out, jobs, scheduler=scheduler, collect=collect, progress=progress)
    if code != 0:
        raise RunError(f"sweep into {out} stopped (exit status {code}); run it again to resume")
    frame = pd.read_csv(os.path.join(out, "results.csv"))
    frame.attrs["out"] = out
    return frame


@dataclass(frozen=True)
class Margin:
    """A margin search's outcome (margin.json): for each seed the largest value of ``key``
    that met the criterion (None when even the lowest failed) and the first that failed
    (None when nothing in the range failed); their mean and 95 % interval."""
    key: str
    criterion: tuple[str, ...]
    margins: tuple[float | None, ...]
    first_failures: tuple[float | None, ...]
    mean: float | None
    interval: tuple[float, float] | None
    alternates: bool
    path: str

    def probes(self):
        """Every run of the search, one row each: seed, value, passed, status, the checks."""
        import pandas as pd
        return pd.read_csv(os.path.join(self.path, "margin.csv"))


def margin(scenario: Mapping | str | os.PathLike, *, vary: str, range: tuple[float, float],
           seeds: int = 1, require: str | None = None, resolution: float | None = None,
           scan: int = 5, jobs: int = 2, out: str | None = None, overrides: Sequence[str] = (),
           scheduler: str | None = None, progress: bool = False) -> Margin:
    """The largest value of the scenario key ``vary`` within ``range`` (lo, hi) at which a
    lockstep run still meets ``require`` (named checks, ``zswarm margin``'s; default
    "arrived,no-collision,formation-error<=0.1"), for each seed: a scan of ``scan`` values,
    then bisection to ``resolution`` (default 1/64 of the range). Each probe is a real run
    under ``out``/runs (a temporary directory by default), reused when asked again.

        zswarm.experiments.margin("scenarios/paper_potential.toml", vary="network.delay_ms",
                      range=(0, 3000), seeds=3)
    """
    from zswarm.experiments import margin as mg
    if out is None:
        out = tempfile.mkdtemp(prefix="zswarm-margin-")
    out = os.path.abspath(out)
    lo, hi = range
    try:
        doc = mg.find(_scenario_file(scenario, out), [vary], [f"{lo}:{hi}"], out, seeds=seeds,
                      require=require or mg.DEFAULT_CRITERION, resolution=resolution, scan=scan,
                      overrides=list(overrides), parallel=jobs, scheduler=scheduler,
                      progress=progress)
    except mg.MarginError as exc:
        raise ScenarioError(str(exc)) from None
    return Margin(key=doc["key"], criterion=tuple(doc["criterion"]),
                  margins=tuple(s["margin"] for s in doc["seeds"]),
                  first_failures=tuple(s["first_failure"] for s in doc["seeds"]),
                  mean=doc["mean"], interval=None if doc["interval"] is None else tuple(doc["interval"]),
                  alternates=any(s["alternates"] for s in doc["seeds"]), path=out)


def _read_json(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise RunError(f"{path}: not found") from None
