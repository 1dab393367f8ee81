"""What a run's summary.json holds, gathered from the world shell at the end of a run
(also when it failed or was interrupted)."""
from __future__ import annotations

import os
import socket
import time
from typing import TYPE_CHECKING, Any

from zswarm.world import lies, record
from zswarm.world.reports import drop_ratio

if TYPE_CHECKING:
    from zswarm.world.process import WorldShell


def summary_of(shell: WorldShell, status: str) -> dict[str, Any]:
    summary: dict[str, Any]
    summary = {"status": status, "reason": shell.reason, "scenario": shell.config.name,
               "run_id": shell.keys.run_id, "clock": shell.config.clock, "seed": shell.config.seed,
               "law": shell.config.law}
    summary.update(shell.core.metrics())
    summary["wall_time_s"] = time.monotonic() - shell.started_wall
    started = getattr(shell, "loop_started", None)
    summary["loop_wall_s"] = None if started is None else time.monotonic() - started
    summary["ticks_per_wall_s"] = (shell.core.tick / summary["loop_wall_s"]
                                   if summary["loop_wall_s"] else None)
    summary["events"] = shell.event_log.events
    summary["robots_rss_peak_mb"] = {str(r): round(mb, 1) for r, mb in
                                     sorted(shell.reports.rss_peak_mb.items())}
    summary.update(lies.summary_fields(shell.lies, shell.reports.suspicions, shell.config.attacks,
                                       shell.core.dt_s))
    summary["world_stops"] = [stop.as_dict() for stop in shell.pauses.stops]
    summary["lost_robots"] = [lost.as_dict() for lost in shell.intake.lost.values()]
    summary["processes"] = {"world": {"pid": os.getpid(), "host": socket.gethostname(),
                                      "exit_code": None}}
    timing = shell.clock.summary()
    if timing is not None:
        summary["realtime"] = timing
    summary["links"] = shell.reports.links_summary()
    summary["drop_ratio"] = drop_ratio(summary["links"])
    rejected = {**shell.intake.rejected, **shell.reports.rejected_at_robots}
    summary["rejected_messages"] = dict(sorted(rejected.items()))
    # {robot: {reason (its numbers as N): count}}; {"report/1": n} messages dropped on
    # arrival for want of room in the world's intake queue (a flood on that robot's key)
    summary["rejected_by_robot"] = {str(r): dict(sorted(v.items()))
                                    for r, v in sorted(shell.intake.rejected_by_robot.items())}
    summary["dropped_unqueued"] = {f"{cls.KIND}/{r}": n for (cls, r), n in sorted(
        shell.intake.dropped.items(), key=lambda kv: (kv[0][1], kv[0][0].KIND))}
    summary.update(shell.meter.summary(sum(shell.reports.cpu_s.values()), shell.core.tick,
                                       len(shell.core.ids)))
    summary["steady"] = shell.meter.steady(
        shell.reports.steady_cpu_s(shell.meter.steady_from), len(shell.core.ids))
    # sessions the router opened; those of no identity of the run, by session id
    with shell.intake.queued_lock:
        summary["sessions"] = {k: (list(v) if isinstance(v, list) else v)
                               for k, v in shell.intake.sessions.items()}
    summary["recording_id"] = shell.recorder.recording_id if shell.recorder else None
    # whether replay.rrd is whole; if not, why and the last tick it holds
    summary["replay"] = shell.recorder.status() if shell.recorder else None
    if shell.ros2 is not None:
        summary["ros2"] = shell.ros2.summary()
    summary["versions"] = record.versions()
    return summary
