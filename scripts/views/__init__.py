"""What a run shows: figures, its outputs found by name (``outputs``: run.mcap, ...), the
replay's checks, the CLI's text of a run, matplotlib without pyplot's global state."""
from __future__ import annotations

import logging
import os

log = logging.getLogger("zswarm.views")


def after_run(run_dir: str, *, figures: tuple[str, ...] | None, mcap: bool) -> list[str]:
    """What a finished run adds to its files: its figures in ``figures``' formats (None:
    none) and, with ``mcap``, output "mcap" (run.mcap; zswarm.views.outputs). These are
    conveniences (the run's own files are whole already), so a failure is returned as a
    warning line, never raised."""
    warnings: list[str] = []
    if not os.path.exists(os.path.join(run_dir, "trajectory.csv")):
        return warnings
    if figures:
        from zswarm.views.figures import write_figures
        try:
            write_figures(run_dir, figures)
        except Exception as exc:
            warnings.append(f"figures not written: {exc}")
    if mcap:
        from zswarm.views import outputs
        try:
            outputs.write("mcap", run_dir)
        except Exception as exc:
            warnings.append(f"run.mcap not written: {exc}")
    for w in warnings:
        log.warning(w)
    return warnings
