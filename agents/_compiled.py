"""The robot's compiled modules, used only while they are their sources' own (setup.py).

mypyc compiles the modules of ``HOT`` at install, and every one of them carries the
digest of all their sources at that moment (``COMPILED_FROM_SHA256``). An editable install
keeps the compiled modules beside sources that may have been edited since, and Python
would import the compiled ones first; compiled modules also call each other directly, not
through their module objects. So it is all or nothing: ``prefer_current`` runs before any
of them is imported (from ``zswarm.agents``' own import) and, if one source changed, loads
every module of ``HOT`` from its source, said once at warning level. Without compiled
modules (a pure install) it does nothing.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import logging
import os
import sys

log = logging.getLogger("zswarm.agents")

# compiled by setup.py, in the order their sources load (each after those it imports);
# the first imports no other of them, so its digest is read without loading the rest
HOT = ("force_rate", "barrier", "control", "report", "core")


def sources_digest(package_dir: str) -> str | None:
    """sha256 over the sources of ``HOT`` (None: a source is missing)."""
    h = hashlib.sha256()
    for name in HOT:
        try:
            with open(os.path.join(package_dir, f"{name}.py"), "rb") as fh:
                h.update(name.encode() + b"\0" + hashlib.sha256(fh.read()).digest())
        except OSError:
            return None
    return h.hexdigest()


def compiled(module: str) -> bool:
    """Whether ``zswarm.agents.<module>`` was imported from its compiled extension."""
    mod = sys.modules.get(f"{__package__}.{module}")
    if mod is None:
        mod = importlib.import_module(f"{__package__}.{module}")
    return isinstance(getattr(mod, "__loader__", None), importlib.machinery.ExtensionFileLoader)


def _load(full: str, path: str) -> object:
    spec = importlib.util.spec_from_file_location(full, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[full] = mod
    spec.loader.exec_module(mod)
    setattr(sys.modules[__package__], full.rsplit(".", 1)[1], mod)
    return mod


def prefer_current(package_dir: str) -> None:
    """Keep the compiled modules in ``package_dir`` if they were compiled from the sources
    beside them; else load every module of ``HOT`` from its source."""
    first = HOT[0]
    full = f"{__package__}.{first}"
    ext = next((p for p in (os.path.join(package_dir, first + s)
                            for s in importlib.machinery.EXTENSION_SUFFIXES) if os.path.exists(p)), None)
    if ext is None or full in sys.modules:
        return
    want = sources_digest(package_dir)
    if want is None:                 # a wheel without sources: the compiled ones are all there is
        return
    why = "changed since they were compiled"
    try:
        if getattr(_load(full, ext), "COMPILED_FROM_SHA256", None) == want:
            return                   # current: the others import as usual, compiled
    except Exception as exc:         # a compiled module that does not load: the sources
        why = f"not loaded compiled ({exc})"
    log.warning("zswarm.agents' compiled modules %s: using their sources (reinstall to "
                "compile them again)", why)
    for name in HOT:
        sys.modules.pop(f"{__package__}.{name}", None)
        sys.modules.pop(f"{__package__}.{name}__mypyc", None)
    for name in HOT:
        _load(f"{__package__}.{name}", os.path.join(package_dir, f"{name}.py"))
