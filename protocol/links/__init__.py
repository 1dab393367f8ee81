"""The links between robots, one module per link model or fault, found by name.

Every module of this package is one of three kinds, told by what it declares:

- **a link model** (``network.model``): a module with a ``channel`` function, its keys
  (``KEYS``, the ``[network.<name>]`` table), their meanings and units (``MEANINGS``,
  ``UNITS``) and the drop causes it reports in the link ledger (``CAUSES``): ``radio`` and
  ``ns3``. What the package does with them is ``zswarm.protocol.links.models``.
- **a link fault**, emulated at the receiver per directed link: a module with its link keys
  (``KEYS``), their meanings (``MEANINGS``), ``active(link)`` and one or more decisions
  (``loses``, ``delay_ms``, ``duplicates``, ``noise``); a fault that loses poses names its
  ledger cause (``CAUSE``, its module name by default): ``delay``, ``loss``, ``burst``,
  ``duplicate``, ``noise`` and ``partition``. What the package does with them is
  ``zswarm.protocol.links.faults`` (the per-link ``Link``).
- **an engine** a model or fault keeps beside it, neither of the above: ``dcf`` (the
  radio's event loop), ``draws`` (the faults' pure draws), and the two modules above.

A new link model or fault is one module here (tests/test_radio.py and tests/test_faults.py
each add one).
"""
from __future__ import annotations

import functools
import importlib
import os
import pkgutil
from types import ModuleType

from zswarm.protocol import compiled as _compiled

# the radio's event loop (dcf) is compiled at install: its compiled module only while it is
# its source's own (zswarm.protocol.compiled)
_compiled.prefer_current(__name__, os.path.dirname(os.path.abspath(__file__)))

HERE = os.path.dirname(os.path.abspath(__file__))
ENGINES = ("faults", "models", "draws", "dcf")     # not models nor faults: not imported to look
DECISIONS = ("loses", "delay_ms", "duplicates", "noise")


@functools.cache
def _members() -> tuple[ModuleType, ...]:
    """The modules here (from their sources) but the engines, imported, by name; listed
    once a process (faults and models both ask)."""
    names = sorted(m.name for m in pkgutil.iter_modules([HERE])
                   if m.name not in ENGINES and os.path.exists(os.path.join(HERE, f"{m.name}.py")))
    return tuple(importlib.import_module(f"{__name__}.{n}") for n in names)


def is_model(m: ModuleType) -> bool:
    """A link model: a module with a ``channel`` function."""
    return callable(getattr(m, "channel", None))


def is_fault(m: ModuleType) -> bool:
    """A link fault: a module with link keys and at least one decision, and no channel."""
    return not is_model(m) and hasattr(m, "KEYS") and any(hasattr(m, d) for d in DECISIONS)


def name_of(m: ModuleType) -> str:
    return m.__name__.rpartition(".")[2]


def found(kind: str, ours: tuple[str, ...]) -> tuple[ModuleType, ...]:
    """The modules of one kind ("model" or "fault"): ``ours`` first, in that order, then any
    other, by name."""
    test = is_model if kind == "model" else is_fault
    got = {name_of(m): m for m in _members() if test(m)}
    return tuple([got[n] for n in ours if n in got] + [got[n] for n in sorted(got) if n not in ours])
