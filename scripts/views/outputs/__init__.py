"""A run's outputs, written from its files and found by name: ``zswarm export --format
NAME`` and ``zswarm run`` (after the run: run.mcap unless ``--no-mcap``) take the module of
this package named as the format. Each module declares ``FILE`` (its default name in the
run directory), ``DESCRIPTION`` (one line, for ``--help``) and ``write(run_dir, path=None)
-> str`` (the path it wrote, whole or not at all); a run it cannot write raises
``OutputError`` naming what is missing. A new output is one module here, nothing else."""
from __future__ import annotations

import importlib
import os
import pkgutil
from types import ModuleType


class OutputError(RuntimeError):
    """A run directory an output cannot be written from (named in the message)."""


def names() -> tuple[str, ...]:
    """The outputs this package holds, by name."""
    return tuple(sorted(m.name for m in pkgutil.iter_modules([os.path.dirname(__file__)])
                        if not m.name.startswith("_")))


def module(name: str) -> ModuleType:
    if name not in names():
        raise OutputError(f"--format: no output {name!r} (ours: {', '.join(names())})")
    return importlib.import_module(f"{__name__}.{name}")


def write(name: str, run_dir: str, path: str | None = None) -> str:
    """Output ``name`` of the run in ``run_dir`` (default ``run_dir/FILE``); its path."""
    return str(module(name).write(run_dir, path))
