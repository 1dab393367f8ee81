"""Link models, found by name: ``network.model`` picks one module of zswarm.protocol.links.

``"links"`` is the per-link fault emulation of zswarm.protocol.links.faults on its own (no
channel: every pose goes out, each directed link drops and delays it by its own
numbers). Any other model is the module of the package named as the model (one with a
``channel`` function, zswarm.protocol.links). The world runs the channel (it knows every
position and every frame); the per-link faults still apply on top of its decisions, at
the receiver. A model may keep its engine in a module beside it, as "radio" keeps its
event loop in ``dcf``; "ns3" reads the same ``[network.radio]`` table as "radio".
"""
from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from zswarm.protocol import links
from zswarm.protocol.schema import F

OURS = ("radio", "ns3")          # ours first, in this order; any other model here follows, by name
MODELS = ("links", *(links.name_of(m) for m in links.found("model", OURS)))


def module(name: str) -> ModuleType | None:
    """The module of model ``name`` (None: "links", no channel)."""
    if name == "links":
        return None
    return importlib.import_module(f"zswarm.protocol.links.{name}")


def _modules() -> dict[str, ModuleType]:
    return {name: m for name in MODELS if (m := module(name)) is not None}


def schema() -> dict[str, F]:
    """The ``[network]`` keys the models add: ``model`` and a table per model."""
    out: dict[str, F] = {"model": F("enum", "links", choices=MODELS)}
    for name, m in _modules().items():
        if m.KEYS:
            out[name] = F("table", {}, sub=dict(m.KEYS))
    return out


def meanings() -> dict[str, str]:
    out = {"network.model": "the link model: \"links\" (per-link faults only) or a channel the world "
                            "runs: \"radio\" (embedded, zswarm.protocol.links.radio) or \"ns3\" (ns-3, "
                            "pip install 'zswarm[ns3]'; reads [network.radio])"
                            + "".join(f" or \"{n}\" (zswarm.protocol.links.{n})"
                                      for n in MODELS[1:] if n not in OURS)
                            + "; the faults apply on top"}
    for name, m in _modules().items():
        out.update({f"network.{name}.{k}": v for k, v in m.MEANINGS.items()})
    return out


def units() -> dict[str, str]:
    return {f"network.{name}.{k}": v for name, m in _modules().items() for k, v in m.UNITS.items()}


def table_of(name: str) -> str | None:
    """The ``[network.<table>]`` model ``name`` reads (its own name unless it says); None for
    "links", which has no channel and no table (``[[network.links]]`` is the per-link
    faults' list, not a model's table)."""
    m = module(name)
    return None if m is None else str(getattr(m, "TABLE", name))


def problem(network: dict[str, Any]) -> str | None:
    """Why the chosen model cannot run this ``[network]`` table, in one line (or None)."""
    m = module(network["model"])
    check = getattr(m, "problem", None)
    table = table_of(network["model"])
    return None if check is None or table is None else check(network.get(table, {}))


def causes(name: str) -> tuple[str, ...]:
    """The drop causes model ``name`` reports (the ledger's columns of its own)."""
    m = module(name)
    return () if m is None else tuple(m.CAUSES)


def channel(name: str, table: dict[str, Any], n: int, *, seed: int, dt_s: float) -> Any:
    """Model ``name``'s channel for ``n`` robots (None: "links")."""
    m = module(name)
    return None if m is None else m.channel(table, n, seed=seed, dt_s=dt_s)
