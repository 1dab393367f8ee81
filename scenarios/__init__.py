"""The scenarios that ship with zswarm (package data: ``zswarm.scenarios.path(name)``)."""
from __future__ import annotations

import os

HERE = os.path.dirname(os.path.abspath(__file__))


def path(name: str) -> str:
    """The file of a shipped scenario, e.g. ``path("paper_potential.toml")``."""
    return os.path.join(HERE, name)


def names() -> list[str]:
    """The shipped scenario files, sorted."""
    return sorted(f for f in os.listdir(HERE) if f.endswith(".toml"))


def describe(name: str) -> str:
    """A shipped scenario's own description (its ``description`` key), or its name."""
    import tomllib
    with open(path(name), "rb") as fh:
        doc = tomllib.load(fh)
    if "description" in doc:
        return str(doc["description"])
    return "a sweep file (zswarm sweep)" if "sweep" in doc or "grid" in doc else name


def copy_to(directory: str, *, overwrite: bool = False) -> list[str]:
    """Copy every shipped scenario into ``directory`` (made if missing); a file already
    there is kept unless ``overwrite``. Returns the files written."""
    import shutil
    os.makedirs(directory, exist_ok=True)
    written = []
    for name in names():
        dest = os.path.join(directory, name)
        if os.path.exists(dest) and not overwrite:
            continue
        shutil.copyfile(path(name), dest)
        written.append(dest)
    return written
