"""The modules mypyc compiles at install (setup.py), used only while they are their
sources' own. Standard library only: setup.py reads this file before zswarm is importable.

``GROUPS``: per package, its folder in the repository and its compiled modules, in the
order their sources load (each after those it imports; the first imports no other of them,
so its digest is read without loading the rest). Every compiled module carries the digest
of all its group's sources at the compile (``COMPILED_FROM_SHA256``). An editable install
keeps the compiled modules beside sources that may have been edited since, and Python
would import the compiled ones first; compiled modules also call each other directly, not
through their module objects. So it is all or nothing per group: ``prefer_current`` runs
from the package's own ``__init__`` before any of them is imported and, if one source
changed, loads every module of the group from its source, said once at warning level.
A group whose compiled modules call another group's (``USES``: the robot's filter calls
the safety envelope's functions) carries that group's sources in its digest too: an
edited envelope sends both groups to their sources, so no compiled caller keeps a stale
callee. Without compiled modules (a pure install) it does nothing.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import logging
import os
import sys

# package: (its folder in the repository, its compiled modules)
GROUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    # the safety certificate's constants (the filter's rows call them per robot per tick)
    "zswarm.protocol": ("protocol", ("envelope",)),
    # a robot's per-tick maths: the force pass, the safety filter, law (11), the report
    # book and the loop logic
    "zswarm.agents": ("agents", ("force_rate", "barrier", "control", "report", "core")),
    # the embedded radio's event loop (network.model = "radio"), run by the world each tick
    "zswarm.protocol.links": (os.path.join("protocol", "links"), ("dcf",)),
    # the world's per-tick maths on Python floats (up to physics.SCALAR_UP_TO robots): the
    # physics step and the collision and formation checks
    "zswarm.world": ("world", ("physics", "checks")),
}


# package: the groups whose compiled modules its compiled modules call directly
USES: dict[str, tuple[str, ...]] = {"zswarm.agents": ("zswarm.protocol",)}


def group_digest(package: str, package_dir: str) -> str | None:
    """The digest a group's compiled modules carry: its sources (in ``package_dir``) and
    those of the groups it uses (found beside it, as in the repository and the install)."""
    folder, names = GROUPS[package]
    root = package_dir
    for _ in folder.split(os.sep):
        root = os.path.dirname(root)
    parts = [sources_digest(package_dir, names)]
    for used in USES.get(package, ()):
        used_folder, used_names = GROUPS[used]
        parts.append(sources_digest(os.path.join(root, used_folder), used_names))
    if any(p is None for p in parts):
        return None
    if len(parts) == 1:
        return parts[0]
    return hashlib.sha256("".join(str(p) for p in parts).encode()).hexdigest()


def sources_digest(package_dir: str, names: tuple[str, ...]) -> str | None:
    """sha256 over the sources ``names`` in ``package_dir`` (None: a source is missing)."""
    h = hashlib.sha256()
    for name in names:
        try:
            with open(os.path.join(package_dir, f"{name}.py"), "rb") as fh:
                h.update(name.encode() + b"\0" + hashlib.sha256(fh.read()).digest())
        except OSError:
            return None
    return h.hexdigest()


def compiled(package: str, module: str) -> bool:
    """Whether ``<package>.<module>`` was imported from its compiled extension."""
    mod = sys.modules.get(f"{package}.{module}")
    if mod is None:
        mod = importlib.import_module(f"{package}.{module}")
    return isinstance(getattr(mod, "__loader__", None), importlib.machinery.ExtensionFileLoader)


def _load(package: str, full: str, path: str) -> object:
    spec = importlib.util.spec_from_file_location(full, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[full] = mod
    spec.loader.exec_module(mod)
    setattr(sys.modules[package], full.rsplit(".", 1)[1], mod)
    return mod


def prefer_current(package: str, package_dir: str) -> None:
    """Keep ``package``'s compiled modules in ``package_dir`` if they were compiled from the
    sources beside them; else load every module of its group from its source."""
    names = GROUPS[package][1]
    first = names[0]
    full = f"{package}.{first}"
    ext = next((p for p in (os.path.join(package_dir, first + s)
                            for s in importlib.machinery.EXTENSION_SUFFIXES) if os.path.exists(p)), None)
    if ext is None or full in sys.modules:
        return
    want = group_digest(package, package_dir)
    if want is None:                 # a wheel without sources: the compiled ones are all there is
        return
    why = "changed since they were compiled"
    try:
        if getattr(_load(package, full, ext), "COMPILED_FROM_SHA256", None) == want:
            return                   # current: the others import as usual, compiled
    except Exception as exc:         # a compiled module that does not load: the sources
        why = f"not loaded compiled ({exc})"
    logging.getLogger(package).warning(
        "%s: compiled modules %s: using their sources (reinstall to compile them again)", package, why)
    for name in names:
        sys.modules.pop(f"{package}.{name}", None)
        sys.modules.pop(f"{package}.{name}__mypyc", None)
    for name in names:
        _load(package, f"{package}.{name}", os.path.join(package_dir, f"{name}.py"))
