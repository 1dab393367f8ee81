"""`zswarm replay RUN_DIR [--check]`: open a run's replay, or check it headless."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys


def contents(path: str) -> dict:
    """What an .rrd holds: recording ids, per-entity rows and tick range, event texts."""
    import rerun as rr
    reader = rr.chunk.RrdReader(path)
    entities: dict[str, dict] = {}
    events: list[tuple[int, str]] = []
    sim_range = [None, None]
    for chunk in reader.stream():
        ent = entities.setdefault(chunk.entity_path, {"rows": 0, "static_rows": 0,
                                                      "tick_min": None, "tick_max": None})
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "tick" not in names:
            ent["static_rows"] += chunk.num_rows
            continue
        ent["rows"] += chunk.num_rows
        ticks = batch.column("tick").to_pylist()
        ent["tick_min"] = min([t for t in [ent["tick_min"], *ticks] if t is not None])
        ent["tick_max"] = max([t for t in [ent["tick_max"], *ticks] if t is not None])
        if "sim_time" in names:
            ns = [v.value if hasattr(v, "value") else v
                  for v in batch.column("sim_time").cast("int64").to_pylist()]
            lo, hi = min(ns) / 1e9, max(ns) / 1e9
            sim_range[0] = lo if sim_range[0] is None else min(sim_range[0], lo)
            sim_range[1] = hi if sim_range[1] is None else max(sim_range[1], hi)
        if chunk.entity_path == "/events" and "TextLog:text" in names:
            for tick, texts in zip(ticks, batch.column("TextLog:text").to_pylist(), strict=False):
                events.extend((tick, t) for t in texts or [])
    ids = [r.recording_id for r in reader.recordings() if r.kind == "recording"] \
        if callable(getattr(reader, "recordings", None)) else [r.recording_id for r in reader.recordings]
    return {"recording_ids": ids, "entities": entities, "events": sorted(events),
            "sim_time_s": sim_range}


def check(run_dir: str) -> tuple[bool, list[str], dict]:
    """(valid, problems, contents) of RUN_DIR/replay.rrd against RUN_DIR/summary.json."""
    path = os.path.join(run_dir, "replay.rrd")
    problems = []
    if not os.path.exists(path):
        return False, [f"{path}: no such file"], {}
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
            summary = json.load(fh)
    except (OSError, ValueError) as exc:
        return False, [f"summary.json unreadable: {exc}"], {}
    try:
        info = contents(path)
    except Exception as exc:   # a damaged file: report, never a traceback
        return False, [f"{path}: not a readable rerun recording ({type(exc).__name__}: {exc})"], {}
    said = summary.get("replay") or {}
    if said.get("complete") is False:          # the world said so: name it first
        held = said.get("last_tick")
        problems.append(f"incomplete: {said.get('reason')}; it holds ticks up to "
                        f"{'none' if held is None else held} of {summary.get('ticks', 0)}")
    if summary.get("recording_id") not in info["recording_ids"]:
        problems.append(f"recording id {info['recording_ids']} is not the run's "
                        f"{summary.get('recording_id')!r}")
    ticks = summary.get("ticks", 0)
    for rid in summary.get("final_states", {}):
        ent = info["entities"].get(f"/map/robots/{rid}")
        if ent is None:
            problems.append(f"robot {rid}: no entity /map/robots/{rid}")
        elif ent["rows"] != ticks:
            problems.append(f"robot {rid}: {ent['rows']} rows for {ticks} ticks")
    logged = sum(1 for _, t in info["events"] if t.startswith("collision:"))
    if logged != len(summary.get("collisions", [])):
        problems.append(f"{logged} collision events logged, summary has {len(summary['collisions'])}")
    return not problems, problems, info


def main(run_dir: str, *, check_only: bool = False, **kw) -> int:
    check_only = check_only or kw.get("check", False)
    path = os.path.join(run_dir, "replay.rrd")
    if check_only:
        ok, problems, info = check(run_dir)
        if info:
            print(f"{path}: recording {', '.join(info['recording_ids'])}")
            lo, hi = info["sim_time_s"]
            if lo is not None:
                print(f"sim_time {lo:.2f} s .. {hi:.2f} s")
            for ent, e in sorted(info["entities"].items()):
                span = "" if e["tick_min"] is None else f"  ticks {e['tick_min']}..{e['tick_max']}"
                print(f"  {ent:40s} {e['rows']:6d} rows{span}" + (f"  (+{e['static_rows']} static)"
                                                                  if e["static_rows"] else ""))
            print(f"events: {len(info['events'])}")
        for p in problems:
            print(f"zswarm: error: {p}", file=sys.stderr)
        return 0 if ok else 1
    if not os.path.exists(path):
        print(f"zswarm: error: {path}: no such file", file=sys.stderr)
        return 2
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print(f"zswarm: error: no display here; open {path} with `rerun {path}` on a machine "
              f"with one, or use --check", file=sys.stderr)
        return 1
    viewer = shutil.which("rerun")
    cmd = [viewer, path] if viewer else [sys.executable, "-m", "rerun", path]
    return subprocess.call(cmd)
