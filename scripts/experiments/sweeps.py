"""`zswarm sweep SWEEP.toml --out DIR`: a grid of overrides x seeds over a base scenario.

The sweep file::

    base = "paper_leader_follower.toml"     # relative to the sweep file
    seeds = [1, 2, 3]                       # or a count: seeds = 3 (1..3)
    parallel = 2                            # runs at once (default: fits 2 cores)
    set = ["max_time_s=90"]                 # overrides applied to every run
    [grid]
    "network.loss" = [0.0, 0.1, 0.2, 0.4]
    "network.delay_ms" = [0, 50, 200]

``base`` may also be a grid key (scenario files, relative to the sweep file): a sweep
over N is a grid over ``swarm_10.toml``, ``swarm_30.toml``, ...; its cells carry the
robot count (``robots``), the plots' x axis when ``base`` is the first key. Besides the
outcome, each run gives the channel's delivered share (``delivered_share``: the channel's
ledger with ``network.model = "radio"`` or ``"ns3"``, else the robots' counts) and the
median over links of the pose age's median and 99th percentile.

Writes DIR/runs/<cell>-seed<k>/ (each a normal run directory), DIR/results.csv (one row
per run), DIR/aggregate.csv (per cell: mean and 95 % confidence interval) and
DIR/plots/<metric>.png. A run that fails is recorded as failed with its reason and the
sweep goes on; re-running the same command skips the runs that completed (arrived or
timed out) and runs the failed and unfinished ones again.
"""
from __future__ import annotations

import csv
import itertools
import json
import os
import shutil
import sys

import numpy as np

from zswarm.experiments.engine import ended_summary
from zswarm.protocol import scenario as scn

METRICS = ("arrived", "arrival_time_s", "collisions", "min_obstacle_clearance_m",
           "formation_error_final_m", "formation_error_rms_m", "drop_ratio", "delivered_share",
           "pose_age_ms_p50", "pose_age_ms_p99", "wall_time_s")
SWEEP_KEYS = {"base", "seeds", "parallel", "set", "grid", "name", "description"}
# what each metric is, for the plots' axes and which interval it gets
UNITS = {"arrived": "share of runs arrived", "arrival_time_s": "arrival time (s)",
         "collisions": "collisions per run", "min_obstacle_clearance_m": "min obstacle clearance (m)",
         "formation_error_final_m": "final formation error (m)",
         "formation_error_rms_m": "rms formation error (m)", "drop_ratio": "pose drop ratio",
         "delivered_share": "delivered share of frames", "pose_age_ms_p50": "pose age, median (ms)",
         "pose_age_ms_p99": "pose age, 99th percentile (ms)", "wall_time_s": "wall time (s)"}
NON_NEGATIVE = {"arrival_time_s", "collisions", "formation_error_final_m", "formation_error_rms_m",
                "drop_ratio", "delivered_share", "pose_age_ms_p50", "pose_age_ms_p99", "wall_time_s"}


# the median and a tail figure of each metric per cell, with bootstrap intervals
TAILS = {"median": lambda v, axis: np.median(v, axis=axis),
         "p90": lambda v, axis: np.quantile(v, 0.9, axis=axis)}


class SweepError(ValueError):
    pass


def load_sweep(path: str) -> dict:
    try:
        raw = scn.read_toml(path, "sweep")
    except scn.ScenarioError as exc:
        raise SweepError(str(exc)) from None
    for key in raw:
        if key not in SWEEP_KEYS:
            raise SweepError(f"unknown key '{key}' in sweep file (known: {', '.join(sorted(SWEEP_KEYS))})")
    here = os.path.dirname(os.path.abspath(path))
    grid = dict(raw.get("grid", {}))
    if isinstance(grid.get("base"), list):
        if not grid["base"] or not all(isinstance(b, str) for b in grid["base"]):
            raise SweepError("grid.base: expected a list of scenario files (relative to the sweep file)")
        grid["base"] = [os.path.join(here, b) for b in grid["base"]]
    elif "base" not in raw or not isinstance(raw["base"], str):
        raise SweepError("missing required key 'base' (the scenario file, relative to the sweep file; "
                         "or a list of them as grid.base)")
    base = os.path.join(here, raw["base"]) if isinstance(raw.get("base"), str) else grid["base"][0]
    parallel = raw.get("parallel", max(1, (os.cpu_count() or 2)))
    return spec(base, grid, raw.get("seeds", [1]), raw.get("set", []), parallel)


def is_sweep_file(path: str) -> bool:
    """A sweep file (it names its ``base`` scenario, or its grid's), not a scenario."""
    try:
        raw = scn.read_toml(path, "sweep")
    except scn.ScenarioError:
        return False
    return "base" in raw or "base" in (raw.get("grid") if isinstance(raw.get("grid"), dict) else {})


def spec(base: str, grid, seeds, fixed, parallel) -> dict:
    """A sweep checked whole: every cell gives a valid scenario before anything runs.
    ``seeds``: a count (1..n) or a list of ints; ``grid``: key -> [values]; ``fixed``:
    overrides ("KEY=VALUE") applied to every run."""
    if type(seeds) is int and seeds > 0:
        seeds = list(range(1, seeds + 1))
    if not (isinstance(seeds, list) and seeds and all(type(s) is int for s in seeds)):
        raise SweepError(f"seeds: expected a positive count or a list of ints, got {seeds!r}")
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise SweepError("grid: expected a table of key = [values, ...]")
    if not (isinstance(fixed, list) and all(isinstance(s, str) for s in fixed)):
        raise SweepError("set: expected a list of \"KEY=VALUE\" strings")
    if type(parallel) is not int or parallel < 1:
        raise SweepError(f"parallel: expected an int >= 1, got {parallel!r}")
    for values in itertools.product(*grid.values()):
        cell = dict(zip(grid, values, strict=True))
        scn.load(cell.pop("base", base), fixed + [f"{k}={_toml(v)}" for k, v in cell.items()])
    return {"base": base, "seeds": seeds, "grid": grid, "set": fixed, "parallel": parallel}


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def _cell_name(keys, values) -> str:
    named = (f"{k.split('.')[-1]}={_shown(k, v)}" for k, v in zip(keys, values, strict=False))
    return "_".join(named) or "base"


def _shown(key: str, value):
    """A cell's value as its name and tables show it (a base scenario: its file's stem)."""
    return os.path.splitext(os.path.basename(value))[0] if key == "base" else value


def plan(sw: dict) -> list[dict]:
    keys = list(sw["grid"])
    robots = ({b: len(scn.robot_ids(scn.load(b, sw["set"]))) for b in sw["grid"]["base"]}
              if "base" in keys else {})            # each base scenario's robot count, once
    out = []
    for values in itertools.product(*sw["grid"].values()):
        cell = dict(zip(keys, values, strict=True))
        base = cell.pop("base", sw["base"])
        shown = {k: _shown(k, v) for k, v in zip(keys, values, strict=True)}
        if "base" in keys:
            shown["robots"] = robots[base]
        for seed in sw["seeds"]:
            out.append({"cell": shown, "seed": seed, "base": base,
                        "name": f"{_cell_name(keys, values)}-seed{seed}",
                        "overrides": sw["set"] + [f"{k}={_toml(v)}" for k, v in cell.items()]})
    return out


def _done(run_dir: str):
    """The summary of a run a resumed sweep keeps (it completed), else None."""
    s = ended_summary(run_dir)
    return s if s and s["status"] != "failed" else None


def row_of(job: dict, s: dict) -> dict:
    row = dict(job["cell"])
    row["seed"] = job["seed"]
    row["status"] = s.get("status")
    for m in METRICS:
        v = s.get(m)
        row[m] = len(v) if m == "collisions" and isinstance(v, list) else v   # the rest: below
    ages = [link for link in (s.get("links") or {}).values() if link.get("age_ms_p50") is not None]
    row["delivered_share"] = ((s.get("network") or {}).get("watched_delivered_share")
                              if (s.get("network") or {}).get("model", "links") != "links"
                              else (None if s.get("drop_ratio") is None else 1.0 - s["drop_ratio"]))
    for q in ("p50", "p99"):
        row[f"pose_age_ms_{q}"] = float(np.median([a[f"age_ms_{q}"] for a in ages])) if ages else None
    row["reason"] = s.get("reason", "")
    return row


def aggregate(rows: list[dict], keys: list[str]) -> list[dict]:
    """Per cell: for each metric its mean and 95 % interval (``_lo``, ``_hi``; ``_ci95`` is
    the half-width of a symmetric one). ``arrived`` is a proportion: Wilson score interval.
    The others: Student-t on the runs' values, the low end clipped at 0 for quantities that
    cannot be negative, and their median and 90th percentile (``_median``, ``_p90``, each
    with ``_lo`` and ``_hi``) with percentile-bootstrap intervals (3 runs or more)."""
    from zswarm.experiments import stats
    cells: dict[tuple, list] = {}
    for r in rows:
        cells.setdefault(tuple(r[k] for k in keys), []).append(r)
    out = []
    for cell, rs in cells.items():
        ok = [r for r in rs if r["status"] != "failed"]
        agg = dict(zip(keys, cell, strict=False))
        agg["runs"], agg["failed"] = len(rs), len(rs) - len(ok)
        for m in METRICS:
            vals = [float(r[m]) for r in ok if r[m] is not None and r[m] != ""]
            if m == "arrived":
                mean, lo, hi = stats.wilson(int(sum(vals)), len(vals))
                half = None
            else:
                mean, lo, hi = stats.mean_interval(vals, non_negative=m in NON_NEGATIVE)
                half = None if hi is None else hi - mean
            agg[f"{m}_mean"], agg[f"{m}_ci95"], agg[f"{m}_lo"], agg[f"{m}_hi"] = mean, half, lo, hi
            if m != "arrived":
                for name, statistic in TAILS.items():
                    v, lo, hi = stats.bootstrap_interval(vals, statistic)
                    agg[f"{m}_{name}"], agg[f"{m}_{name}_lo"], agg[f"{m}_{name}_hi"] = v, lo, hi
        out.append(agg)
    return out


def write_csv(path: str, rows: list[dict]) -> None:
    import io

    from zswarm.world.record import write_atomic
    if not rows:
        write_atomic(path, "")
        return
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_atomic(path, buf.getvalue())


def _label(key: str) -> str:
    """An axis label for a dotted scenario key, with its unit from the key's name."""
    from zswarm.protocol.scenario_meanings import unit_of
    unit = unit_of(key)
    return f"{key} ({unit})" if unit else key


def plot(out_dir: str, agg: list[dict], keys: list[str]) -> list[str]:
    from zswarm.views.mpl import plt
    os.makedirs(os.path.join(out_dir, "plots"), exist_ok=True)
    paths = []
    x_key = keys[0] if keys else None
    line_key = keys[1] if len(keys) > 1 and keys[1] != "robots" else None
    if x_key == "base":                          # a sweep over N: against the robot count
        x_key = "robots"
    for m in METRICS:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        groups: dict = {}
        for a in agg:
            groups.setdefault(a.get(line_key) if line_key else None, []).append(a)
        for g, items in sorted(groups.items(), key=lambda kv: (kv[0] is None, kv[0])):
            items = sorted(items, key=lambda a: a[x_key] if x_key else 0)
            xs = [a[x_key] if x_key else 0 for a in items]
            ys = [a[f"{m}_mean"] if a[f"{m}_mean"] is not None else float("nan") for a in items]
            below = [y - a[f"{m}_lo"] if a[f"{m}_lo"] is not None else 0.0
                     for y, a in zip(ys, items, strict=True)]
            above = [a[f"{m}_hi"] - y if a[f"{m}_hi"] is not None else 0.0
                     for y, a in zip(ys, items, strict=True)]
            ax.errorbar(xs, ys, yerr=[below, above], marker="o", capsize=3,
                        label=f"{_label(line_key)} = {g}" if line_key else None)
        ax.set_xlabel(_label(x_key) if x_key else "")
        ax.set_ylabel(UNITS.get(m, m))
        how = "Wilson" if m == "arrived" else "Student-t"
        ax.set_title(f"{UNITS.get(m, m)}: mean and 95 % interval ({how})")
        ax.grid(True, alpha=0.3)
        if line_key:
            ax.legend()
        fig.tight_layout()
        path = os.path.join(out_dir, "plots", f"{m}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def main(sweep_path: str, out_dir: str, parallel: int | None = None, *,
         scheduler: str | None = None, collect: bool = False) -> int:
    """``zswarm sweep``. ``scheduler``: run each run as a task on the Dask cluster there
    (zswarm.experiments.engine); ``collect``: its workers send the finished runs back instead of
    writing them here."""
    sw = load_sweep(sweep_path)
    code, agg = execute(sw, out_dir, parallel, scheduler=scheduler, collect=collect,
                        say=lambda text: print(text, file=sys.stderr), progress=True)
    if code == 0:
        print_table(agg, list(sw["grid"]) + (["robots"] if "base" in sw["grid"] else []))
        print(f"files: {os.path.abspath(out_dir)} (results.csv, aggregate.csv, plots/)")
    return code


def execute(sw: dict, out_dir: str, parallel: int | None = None, *, scheduler: str | None = None,
            collect: bool = False, say=lambda text: None, progress: bool = False
            ) -> tuple[int, list[dict]]:
    """Run (or resume) the sweep ``sw`` (``spec``, ``load_sweep``) into ``out_dir``:
    results.csv, aggregate.csv and plots/. Returns the exit status (0, or 130 when
    interrupted) and the aggregate rows. ``say`` takes its messages."""
    from tqdm import tqdm

    from zswarm.experiments.engine import engine_for
    out_dir = os.path.abspath(out_dir)
    runs_dir = os.path.join(out_dir, "runs")
    os.makedirs(runs_dir, exist_ok=True)
    jobs = plan(sw)
    done = {j["name"]: _done(os.path.join(runs_dir, j["name"])) for j in jobs}
    todo = [j for j in jobs if done[j["name"]] is None]
    again = sum(1 for j in todo if os.path.exists(os.path.join(runs_dir, j["name"])))
    for j in todo:                          # a failed or half-written run: from scratch
        shutil.rmtree(os.path.join(runs_dir, j["name"]), ignore_errors=True)
    say(f"sweep: {len(jobs)} runs, {len(jobs) - len(todo)} already done, {len(todo)} to run"
        + (f" ({again} failed or unfinished before: run again)" if again else ""))
    results = {n: s for n, s in done.items() if s is not None}
    engine = engine_for(scheduler, slots=parallel or sw["parallel"], collect=collect)
    try:
        with tqdm(total=len(todo), unit="run", file=sys.stderr, disable=not (todo and progress)) as bar:
            futures = {engine.submit(j["base"], j, runs_dir): j for j in todo}
            try:
                for fut in engine.as_completed(futures):
                    j = futures[fut]
                    results[j["name"]] = s = engine.outcome(fut, j, runs_dir)
                    # results.csv grows as runs finish: an interrupted sweep shows what it has
                    write_csv(os.path.join(out_dir, "results.csv"),
                              [row_of(k, results[k["name"]]) for k in jobs if k["name"] in results])
                    if s.get("status") == "failed":
                        text = f"run {j['name']} failed: {s.get('reason')}"
                        tqdm.write(text, file=sys.stderr) if progress else say(text)
                    bar.update(1)
            except KeyboardInterrupt:
                engine.cancel(futures)
                say("sweep: interrupted; run the same command again to resume")
                return 130, []
    finally:
        engine.close()
    rows = [row_of(j, results[j["name"]]) for j in jobs]
    write_csv(os.path.join(out_dir, "results.csv"), rows)
    keys = list(sw["grid"]) + (["robots"] if "base" in sw["grid"] else [])
    agg = aggregate(rows, keys)
    write_csv(os.path.join(out_dir, "aggregate.csv"), agg)
    plot(out_dir, agg, keys)
    return 0, agg


def print_table(agg: list[dict], keys: list[str]) -> None:
    cols = [*keys, "runs", "arrived", "collisions", "min clearance m", "form. err final m",
            "form. err rms m", "drop ratio", "delivered", "pose age p50 ms"]
    print(" | ".join(cols))
    print(" | ".join("---" for _ in cols))
    for a in agg:
        def f(m, digits=3, a=a):
            v, lo, hi = a[f"{m}_mean"], a[f"{m}_lo"], a[f"{m}_hi"]
            if v is None:
                return "-"
            return f"{v:.{digits}f}" + (f" [{lo:.{digits}f}, {hi:.{digits}f}]" if lo is not None else "")
        print(" | ".join([*(str(a[k]) for k in keys), str(a["runs"]), f("arrived", 2),
                          f("collisions", 2), f("min_obstacle_clearance_m"),
                          f("formation_error_final_m"), f("formation_error_rms_m"), f("drop_ratio"),
                          f("delivered_share"), f("pose_age_ms_p50", 1)]))
