"""`zswarm compare RUN_A RUN_B [...] --out DIR`: runs side by side.

Writes DIR/compare.rrd: every run on the same ``tick`` and ``sim_time`` timelines under a
root of its own (``/runs/<name>/map/...``, ``/runs/<name>/series/...``), with a blueprint
that sets their maps side by side and overlays their speeds and their spread (the largest
distance of a robot from the formation's centroid). Writes
DIR/compare.json and prints it as a table: ``first_divergent_tick`` (the first tick at
which any robot's row of trajectory.csv differs from the first run's; null when the
trajectories are identical) and, for each metric of the summary, each run's value and its
difference from the first run.
"""
from __future__ import annotations

import json
import os

import numpy as np

METRICS = ("status", "arrived", "arrival_time_s", "ticks", "collisions", "min_pair_distance_m",
           "min_obstacle_clearance_m", "formation_error_final_m", "formation_error_rms_m",
           "shape_error_final_m", "orientation_error_final_rad", "drop_ratio",
           # motion quality over every robot (summary.json motion)
           "reversals", "min_speed_mps", "max_jerk_mps3", "path_length_max_m")
MOTION = {"reversals": ("reversals", sum), "min_speed_mps": ("min_speed_mps", min),
          "max_jerk_mps3": ("max_jerk_mps3", max), "path_length_max_m": ("path_length_m", max)}


class CompareError(ValueError):
    pass


def _names(paths: list[str]) -> list[str]:
    names, seen = [], {}
    for p in paths:
        base = os.path.basename(os.path.normpath(p)) or "run"
        seen[base] = seen.get(base, 0) + 1
        names.append(base if seen[base] == 1 else f"{base}-{seen[base]}")
    return names


def _rows(path: str) -> list[bytes]:
    with open(os.path.join(path, "trajectory.csv"), "rb") as fh:
        return fh.read().splitlines()[1:]


def first_divergent_tick(a: list[bytes], b: list[bytes]) -> int | None:
    """The tick of the first row that differs (a row missing in one counts), else None."""
    for ra, rb in zip(a, b, strict=False):
        if ra != rb:
            return int((ra or rb).split(b",", 1)[0])
    if len(a) != len(b):
        longer = a if len(a) > len(b) else b
        return int(longer[min(len(a), len(b))].split(b",", 1)[0])
    return None


def _value(s: dict, key: str):
    if key in MOTION:
        field, fold = MOTION[key]
        per_robot = (s.get("motion") or {}).get(field)
        return fold(per_robot.values()) if per_robot else None
    v = s.get(key)
    return len(v) if key == "collisions" and isinstance(v, list) else v


def comparison(paths: list[str]) -> dict:
    for p in paths:
        for name in ("summary.json", "trajectory.csv"):
            if not os.path.exists(os.path.join(p, name)):
                raise CompareError(f"{p}: not a run directory (no {name})")
    names = _names(paths)
    summaries = []
    for p in paths:
        with open(os.path.join(p, "summary.json"), encoding="utf-8") as fh:
            summaries.append(json.load(fh))
    base_rows = _rows(paths[0])
    runs = [{"name": n, "path": os.path.abspath(p),
             "first_divergent_tick": None if k == 0 else first_divergent_tick(base_rows, _rows(p))}
            for k, (n, p) in enumerate(zip(names, paths, strict=False))]
    metrics = {}
    for key in METRICS:
        values = [_value(s, key) for s in summaries]
        base = values[0]
        diffs = [(v - base) if isinstance(v, (int, float)) and isinstance(base, (int, float))
                 and not isinstance(v, bool) else None for v in values]
        metrics[key] = {"values": dict(zip(names, values, strict=True)),
                        "difference": dict(zip(names, diffs, strict=True))}
    divergent = [r["first_divergent_tick"] for r in runs[1:] if r["first_divergent_tick"] is not None]
    return {"runs": runs, "first_divergent_tick": min(divergent) if divergent else None,
            "metrics": metrics}


def write_rrd(path: str, paths: list[str], names: list[str]) -> None:
    import rerun as rr
    import rerun.blueprint as rrb
    rec = rr.RecordingStream("zswarm-compare", recording_id="compare-" + "-".join(names)[:60])
    views = [rrb.Spatial2DView(origin=f"/runs/{n}/map", name=f"{n}: map") for n in names]
    series = [rrb.TimeSeriesView(origin="/", contents=[f"/runs/{n}/series/speed/**" for n in names],
                                 name="speed (m/s), every run"),
              rrb.TimeSeriesView(origin="/", contents=[f"/runs/{n}/series/spread" for n in names],
                                 name="largest distance from the centroid (m), every run")]
    rec.save(path, default_blueprint=rrb.Blueprint(rrb.Vertical(rrb.Horizontal(*views),
                                                                rrb.Horizontal(*series),
                                                                row_shares=[3, 2])))
    for name, run in zip(names, paths, strict=False):
        data = np.genfromtxt(os.path.join(run, "trajectory.csv"), delimiter=",", names=True)
        data = np.atleast_1d(data)
        ticks = np.unique(data["tick"]).astype(np.int64)
        for rid in np.unique(data["robot_id"]).astype(int):
            rows = data[data["robot_id"] == rid]
            idx = [rr.TimeColumn("tick", sequence=rows["tick"].astype(np.int64)),
                   rr.TimeColumn("sim_time", duration=rows["t_s"])]
            xy = np.column_stack([rows["x_m"], rows["y_m"]])
            rec.send_columns(f"/runs/{name}/map/robots/{rid}", indexes=idx,
                             columns=rr.Points2D.columns(positions=xy, radii=np.full(len(xy), 0.2)))
            rec.send_columns(f"/runs/{name}/series/speed/{rid}", indexes=idx,
                             columns=rr.Scalars.columns(scalars=rows["v_mps"]))
        # the spread of the robots around their centroid, a run-level series every tick
        by_tick = {t: data[data["tick"] == t] for t in ticks}
        spread = np.array([float(np.max(np.hypot(r["x_m"] - r["x_m"].mean(), r["y_m"] - r["y_m"].mean())))
                           for r in by_tick.values()])
        times = np.array([float(r["t_s"][0]) for r in by_tick.values()])
        rec.send_columns(f"/runs/{name}/series/spread", indexes=[
            rr.TimeColumn("tick", sequence=ticks), rr.TimeColumn("sim_time", duration=times)],
            columns=rr.Scalars.columns(scalars=spread))
    rec.flush(timeout_sec=10.0)
    rec.disconnect()


def main(paths: list[str], out_dir: str) -> int:
    if len(paths) < 2:
        raise CompareError("compare: give two or more run directories")
    doc = comparison(paths)
    os.makedirs(out_dir, exist_ok=True)
    from zswarm.world.record import write_json_atomic
    write_json_atomic(os.path.join(out_dir, "compare.json"), doc)
    names = [r["name"] for r in doc["runs"]]
    write_rrd(os.path.join(out_dir, "compare.rrd"), paths, names)
    print(f"first divergent tick: {doc['first_divergent_tick']}"
          + ("  (the trajectories are identical)" if doc["first_divergent_tick"] is None else ""))
    width = max(len(n) for n in names) + 2
    print(f"{'metric':28s}" + "".join(f"{n:>{width + 12}s}" for n in names))
    for key, m in doc["metrics"].items():
        cells = []
        for n in names:
            v, d = m["values"][n], m["difference"][n]
            text = "-" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
            if d not in (None, 0) and n != names[0]:
                text += f" ({d:+.3g})"
            cells.append(f"{text:>{width + 12}s}")
        print(f"{key:28s}" + "".join(cells))
    print(f"files: {out_dir} (compare.json, compare.rrd)")
    return 0
