"""`zswarm margin SCENARIO --vary KEY --range LO:HI --out DIR`: the largest value of one
scenario key (a delay, a loss rate, a burst length...) at which a run still meets a
criterion, searched separately for each seed in lockstep, so each probe is exact and can
be repeated.

The search: a coarse scan of ``--scan`` evenly spaced values over [LO, HI] first (the
response need not be monotone), then bisection between the last passing value before the
first failure and that failure, down to ``--resolution``. Where passes and failures
alternate in the scan, ``margin.json`` says so. Each probe is a normal run directory under
DIR/runs/; a probe already there is not run again (the search resumes).

The criterion is named checks over the run's summary, not free code: ``arrived``,
``no-collision``, ``formation-error<=X``, ``shape-error<=X``, ``lphi-error<=X`` (the
largest of every follower's |l - l_d| and |phi - phi_d|).
"""
from __future__ import annotations

import contextlib
import os
import re
import sys
from concurrent.futures import ThreadPoolExecutor

from zswarm.protocol import scenario as scn

DEFAULT_CRITERION = "arrived,no-collision,formation-error<=0.1"
_BOUND = re.compile(r"^(formation-error|shape-error|lphi-error)<=([0-9.eE+-]+)$")


class MarginError(ValueError):
    pass


def parse_criterion(text: str) -> list[tuple[str, float | None]]:
    """'arrived,no-collision,formation-error<=0.1' as [(name, bound or None), ...]."""
    out = []
    for item in (t.strip() for t in text.split(",") if t.strip()):
        if item in ("arrived", "no-collision"):
            out.append((item, None))
            continue
        m = _BOUND.match(item)
        if not m:
            raise MarginError(f"--require: unknown check {item!r} (known: arrived, no-collision, "
                              "formation-error<=X, shape-error<=X, lphi-error<=X)")
        out.append((m.group(1), float(m.group(2))))
    if not out:
        raise MarginError("--require: no check given")
    return out


def metric(s: dict, name: str) -> float | None:
    """The summary's value for one check (None when the run has none, e.g. failed)."""
    if name == "arrived":
        return 1.0 if s.get("arrived") else 0.0
    if name == "no-collision":
        cols = s.get("collisions")
        return None if cols is None else float(len(cols))
    if name == "formation-error":
        return s.get("formation_error_final_m")
    if name == "shape-error":
        return s.get("shape_error_final_m")
    if name == "lphi-error":
        errs = s.get("lphi_error_final") or {}
        vals = [max(e["l_error_m"], e["phi_error_rad"]) for e in errs.values()]
        return max(vals) if vals else None
    raise MarginError(f"unknown check {name!r}")


def passes(s: dict, criterion) -> tuple[bool, dict]:
    values = {name: metric(s, name) for name, _ in criterion}
    ok = s.get("status") in ("arrived", "timeout", "stalled")
    for name, bound in criterion:
        v = values[name]
        if name == "arrived":
            ok = ok and v == 1.0
        elif name == "no-collision":
            ok = ok and v == 0.0
        else:
            ok = ok and v is not None and v <= bound
    return ok, values


def parse_range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise MarginError(f"--range: expected LO:HI, got {text!r}") from None
    if not lo < hi:
        raise MarginError(f"--range: expected LO < HI, got {text!r}")
    return lo, hi


class Search:
    """The probes of one margin search: run (or reuse) a run per (seed, value)."""

    def __init__(self, scenario: str, key: str, overrides: list[str], criterion, out_dir: str,
                 *, integer: bool, engine, bar=None, tag: str = "") -> None:
        self.scenario, self.key, self.overrides = scenario, key, overrides
        self.criterion, self.out_dir, self.integer = criterion, out_dir, integer
        self.runs_dir = os.path.join(out_dir, "runs")
        self.bar, self.tag, self.engine = bar, tag, engine
        os.makedirs(self.runs_dir, exist_ok=True)

    def value(self, v: float):
        return int(round(v)) if self.integer else round(v, 9)

    def probe(self, seed: int, v) -> dict:
        from zswarm.experiments.sweeps import _done
        name = f"seed{seed}-{self.tag}{self.key}={v}"
        run_dir = os.path.join(self.runs_dir, name)
        s = _done(run_dir)
        if s is None:
            job = {"name": name, "seed": seed, "overrides": self.overrides + [f"{self.key}={v}"]}
            s = self.engine.run(self.scenario, job, self.runs_dir)
        ok, values = passes(s, self.criterion)
        if self.bar is not None:
            self.bar.update(1)
        return {"value": v, "passed": ok, "status": s.get("status"), "metrics": values}


def search_seed(search: Search, seed: int, lo: float, hi: float, scan: int, resolution: float,
                pool: ThreadPoolExecutor) -> dict:
    points = sorted({search.value(lo + (hi - lo) * k / (scan - 1)) for k in range(scan)})
    probes = list(pool.map(lambda v: search.probe(seed, v), points))
    first_fail = next((k for k, p in enumerate(probes) if not p["passed"]), None)
    out = {"seed": seed, "resolution": resolution, "probes": probes, "alternates": False}
    if first_fail is None:
        out.update(margin=points[-1], first_failure=None)
        return out
    out["alternates"] = any(p["passed"] for p in probes[first_fail + 1:])
    if first_fail == 0:
        out.update(margin=None, first_failure=points[0])
        return out
    good, bad = points[first_fail - 1], points[first_fail]
    while bad - good > resolution:
        mid = search.value((good + bad) / 2)
        if mid in (good, bad):                 # an integer key: nothing left between them
            break
        p = search.probe(seed, mid)
        probes.append(p)
        if p["passed"]:
            good = mid
        else:
            bad = mid
    probes.sort(key=lambda p: p["value"])
    out.update(margin=good, first_failure=bad)
    return out


def _estimate(lo: float, hi: float, scan: int, resolution: float) -> int:
    """Probes one seed's search takes, about (for the progress bar's time left)."""
    import math
    return scan + max(0, math.ceil(math.log2(max(1.0, (hi - lo) / (scan - 1) / resolution))))


def main(scenario: str, keys: list[str], ranges: list[str], out_dir: str, *, seeds: int = 1,
         require: str = DEFAULT_CRITERION, resolution: float | None = None, scan: int = 5,
         scan2: int = 5, overrides: list[str] = (), parallel: int = 2,
         scheduler: str | None = None, collect: bool = False) -> int:
    """``zswarm margin``: ``find`` with its progress bar, then its margins in lines."""
    doc = find(scenario, keys, ranges, out_dir, seeds=seeds, require=require,
               resolution=resolution, scan=scan, scan2=scan2, overrides=overrides,
               parallel=parallel, scheduler=scheduler, collect=collect, progress=True)
    key = keys[0]
    boundary = doc["boundary"] if "boundary" in doc else [
        {"value": None, "seeds": doc["seeds"], "mean": doc["mean"], "interval": doc["interval"]}]
    for b in boundary:
        where = "" if b["value"] is None else f"{keys[1]} = {b['value']}: "
        for r in b["seeds"]:
            note = " (passes and failures alternate in the scan)" if r["alternates"] else ""
            print(f"{where}seed {r['seed']}: margin {r['margin']}, first failure {r['first_failure']}{note}")
        if b["mean"] is not None:
            print(f"{where}{key}: margin mean {b['mean']:.4g}" + (
                f", 95 % interval [{b['interval'][0]:.4g}, {b['interval'][1]:.4g}]" if b["interval"] else ""))
    print(f"files: {os.path.abspath(out_dir)} (margin.json, margin.csv, margin.png, runs/)")
    return 0


def find(scenario: str, keys: list[str], ranges: list[str], out_dir: str, *, seeds: int = 1,
         require: str = DEFAULT_CRITERION, resolution: float | None = None, scan: int = 5,
         scan2: int = 5, overrides: list[str] = (), parallel: int = 2,
         scheduler: str | None = None, collect: bool = False, progress: bool = False) -> dict:
    """One key: its margin per seed. Two keys: the boundary curve, a margin of the first
    key for each of ``scan2`` values of the second. ``scheduler``: each probe is a task on
    the Dask cluster there (zswarm.experiments.engine), as many at once as it has threads. Writes
    margin.json (and returns its content), margin.csv and margin.png into ``out_dir``."""
    from tqdm import tqdm

    from zswarm.experiments import stats
    if len(keys) != len(ranges) or len(keys) not in (1, 2):
        raise MarginError("give --vary KEY --range LO:HI once, or twice for a boundary curve")
    criterion = parse_criterion(require)
    key, (lo, hi) = keys[0], parse_range(ranges[0])
    if scan < 2 or scan2 < 2:
        raise MarginError("--scan, --scan2: at least 2 values")
    base = scn.load(scenario, list(overrides))           # a bad key: one line, nothing run
    for v in (lo, hi):
        scn.load(scenario, list(overrides) + [f"{key}={v}"])
    outer = [(None, [])]
    if len(keys) == 2:
        key2, (lo2, hi2) = keys[1], parse_range(ranges[1])
        for v in (lo2, hi2):
            scn.load(scenario, list(overrides) + [f"{key2}={v}"])
        int2 = _is_int_key(base, key2)
        values2 = sorted({(int(round(x)) if int2 else round(x, 9))
                          for x in (lo2 + (hi2 - lo2) * k / (scan2 - 1) for k in range(scan2))})
        outer = [(v2, [f"{key2}={v2}"]) for v2 in values2]
    integer = _is_int_key(base, key)
    resolution = resolution if resolution is not None else (hi - lo) / 64
    out_dir = os.path.abspath(out_dir)
    total = len(outer) * seeds * _estimate(lo, hi, scan, resolution)
    boundary = []
    from zswarm.experiments.engine import engine_for
    engine = engine_for(scheduler, slots=parallel, collect=collect)
    with contextlib.closing(engine), ThreadPoolExecutor(max_workers=engine.slots) as pool, \
            tqdm(total=total, unit="run", file=sys.stderr, desc="margin", disable=not progress) as bar:
        for v2, extra in outer:
            search = Search(os.path.abspath(scenario), key, list(overrides) + extra, criterion,
                            out_dir, integer=integer, engine=engine, bar=bar,
                            tag="" if v2 is None else f"{keys[1]}={v2}-")
            results = [search_seed(search, seed, lo, hi, scan, resolution, pool)
                       for seed in range(1, seeds + 1)]
            margins = [float(r["margin"]) for r in results if r["margin"] is not None]
            mean, low, high = stats.mean_interval(margins)
            boundary.append({"value": v2, "seeds": results, "mean": mean,
                             "interval": None if low is None else [low, high]})
    doc = {"key": key, "range": [lo, hi],
           "criterion": [n if b is None else f"{n}<={b:g}" for n, b in criterion]}
    if len(keys) == 1:
        doc.update(seeds=boundary[0]["seeds"], mean=boundary[0]["mean"], interval=boundary[0]["interval"])
    else:
        doc.update(key2=keys[1], boundary=boundary)
    _write(out_dir, doc, criterion, boundary, keys)
    return doc


def _write(out_dir: str, doc: dict, criterion, boundary: list[dict], keys: list[str]) -> None:
    from zswarm.world.record import write_atomic, write_json_atomic
    write_json_atomic(os.path.join(out_dir, "margin.json"), doc)
    head = ([keys[1]] if len(keys) == 2 else []) + ["seed", "value", "passed", "status"]
    lines = [",".join(head + [n for n, _ in criterion])]
    for b in boundary:
        for r in b["seeds"]:
            for p in r["probes"]:
                lines.append(",".join(([str(b["value"])] if len(keys) == 2 else [])
                                      + [str(r["seed"]), str(p["value"]), str(int(p["passed"])), p["status"]]
                                      + ["" if p["metrics"][n] is None else repr(p["metrics"][n])
                                         for n, _ in criterion]))
    write_atomic(os.path.join(out_dir, "margin.csv"), "\n".join(lines) + "\n")
    if len(keys) == 1:
        plot(out_dir, doc)
    else:
        plot_boundary(out_dir, doc)


def _is_int_key(sc: dict, key: str) -> bool:
    node = sc
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node.get(part)
        if node is None:
            return False
    return type(node) is int


def plot(out_dir: str, doc: dict) -> str:
    from zswarm.experiments.sweeps import _label
    from zswarm.views.mpl import plt
    names = [c.split("<=")[0] for c in doc["criterion"]]
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.2 * len(names) + 0.8), sharex=True, squeeze=False)
    for ax, name, text in zip(axes[:, 0], names, doc["criterion"], strict=False):
        for r in doc["seeds"]:
            xs = [p["value"] for p in r["probes"] if p["metrics"][name] is not None]
            ys = [p["metrics"][name] for p in r["probes"] if p["metrics"][name] is not None]
            line, = ax.plot(xs, ys, marker="o", ms=3, label=f"seed {r['seed']}")
            if r["margin"] is not None:
                ax.axvline(r["margin"], color=line.get_color(), ls="--", lw=1)
        if "<=" in text:
            ax.axhline(float(text.split("<=")[1]), color="0.4", ls=":", lw=1)
        ax.set_ylabel({"arrived": "arrived (1/0)", "no-collision": "collisions"}.get(name, f"{name} (m)"))
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title(f"margin of {doc['key']}: criterion {', '.join(doc['criterion'])}\n"
                         "dashed: each seed's margin (the largest passing value)", fontsize=9)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel(_label(doc["key"]))
    fig.tight_layout()
    path = os.path.join(out_dir, "margin.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_boundary(out_dir: str, doc: dict) -> str:
    """The boundary curve: the first key's margin against the second key, per seed."""
    from zswarm.experiments.sweeps import _label
    from zswarm.views.mpl import plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    xs = [b["value"] for b in doc["boundary"]]
    n_seeds = max(len(b["seeds"]) for b in doc["boundary"])
    for k in range(n_seeds):
        ys = [b["seeds"][k]["margin"] if k < len(b["seeds"]) and b["seeds"][k]["margin"] is not None
              else float("nan") for b in doc["boundary"]]
        ax.plot(xs, ys, marker="o", ms=4, lw=1, label=f"seed {k + 1}")
    ax.plot(xs, [b["mean"] if b["mean"] is not None else float("nan") for b in doc["boundary"]],
            color="k", lw=2, label="mean")
    ax.set_xlabel(_label(doc["key2"]))
    ax.set_ylabel(f"margin of {_label(doc['key'])}")
    ax.set_title(f"boundary: the largest passing {doc['key']} for each {doc['key2']}\n"
                 f"criterion {', '.join(doc['criterion'])}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(out_dir, "margin.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
