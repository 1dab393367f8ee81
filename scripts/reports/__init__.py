"""What a run shows: figures, the MCAP export, the replay's checks, the CLI's text of a run,
matplotlib without pyplot's global state."""
from __future__ import annotations

import logging
import os

log = logging.getLogger("zswarm.reports")


def after_run(run_dir: str, *, figures: tuple[str, ...] | None, mcap: bool) -> list[str]:
    """What a finished run adds to its files: its figures in ``figures``' formats (None:
    none) and run.mcap. These are conveniences (the run's own files are whole already), so
    a failure is returned as a warning line, never raised."""
    warnings: list[str] = []
    if not os.path.exists(os.path.join(run_dir, "trajectory.csv")):
        return warnings
    if figures:
        from zswarm.reports import report
        try:
            report.write_figures(run_dir, figures)
        except Exception as exc:
            warnings.append(f"figures not written: {exc}")
    if mcap:
        from zswarm.reports import mcap_export
        try:
            mcap_export.write_mcap(run_dir)
        except Exception as exc:
            warnings.append(f"run.mcap not written: {exc}")
    for w in warnings:
        log.warning(w)
    return warnings
