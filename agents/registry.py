"""The control laws found by name: ours, one module each in ``zswarm.agents.laws``
(``formation.law = "<name>"``: its ``law``; the names as ``zswarm.protocol.laws`` reads
them), and a user's ``package.module:function``. Apart from the laws themselves, so no law
module imports another to be found."""
from __future__ import annotations

import importlib

from zswarm.agents.laws import Law, LawError
from zswarm.protocol import laws as declared


def ours() -> tuple[str, ...]:
    return tuple(declared.declared())


def _cwd_on_path() -> None:
    """A user's law module is found from the directory the command was started in."""
    import os
    import sys
    here = os.environ.get("ZSWARM_CWD") or os.getcwd()
    if here not in sys.path:
        sys.path.append(here)


def _user_law(name: str) -> tuple[str, str] | None:
    """None for one of ours; (module, function) for a user's law; LawError otherwise."""
    if name in declared.declared():
        return None
    if ":" not in name:
        raise LawError(f"formation.law: unknown law {name!r} (ours: {', '.join(ours())}; "
                       f"or give package.module:function)")
    _cwd_on_path()
    mod_name, _, fn_name = name.partition(":")
    return mod_name, fn_name


def check_name(name: str) -> None:
    """Check a law name without running user code: ours by name, or a ``module:function``
    whose module can be found. (The robots import it; the launcher never does.)"""
    import importlib.util
    user = _user_law(name)
    if user is None:
        return
    mod_name, fn_name = user
    try:
        found = importlib.util.find_spec(mod_name)
    except (ImportError, ValueError) as exc:
        raise LawError(f"formation.law: cannot find module {mod_name!r}: {exc}") from None
    if found is None or not fn_name.isidentifier():
        raise LawError(f"formation.law: cannot find module {mod_name!r} or bad function name {fn_name!r}")


def resolve(name: str) -> Law:
    """Our law by name, or a user's ``package.module:function``."""
    user = _user_law(name)
    if user is None:
        mine: Law = importlib.import_module(f"zswarm.agents.laws.{name}").law
        return mine
    mod_name, fn_name = user
    try:
        module = importlib.import_module(mod_name)
    except Exception as exc:
        raise LawError(f"formation.law: cannot import {mod_name!r}: {exc}") from None
    fn = getattr(module, fn_name, None)
    if not callable(fn):
        raise LawError(f"formation.law: {mod_name!r} has no function {fn_name!r}")
    law: Law = fn
    return law
