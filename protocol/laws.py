"""Our control laws as the rest of zswarm knows them: one module each in
``zswarm.agents.laws`` (``agents/laws/<name>.py``), read here, not imported (the protocol
sits below the robots' code, and a world or a launcher runs no law). Each module declares,
as plain literals beside its ``law`` function:

- ``LEADER_FOLLOWER``: whether it flies l-phi slots behind a leader (the formation's slots,
  who reads whose pose and what a loss re-forms follow from it);
- ``MEANING``: its line in the scenario reference (``formation.law``).

A new law is one file there; a user's own law stays ``package.module:function`` (not
leader-follower)."""
from __future__ import annotations

import ast
import os
from dataclasses import dataclass
from functools import lru_cache

# zswarm.agents.laws, beside this package in every layout (the repository's folders, an
# installed or an editable package)
LAWS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "agents", "laws")


@dataclass(frozen=True)
class LawDeclaration:
    name: str
    leader_follower: bool
    meaning: str


def _declaration(name: str, path: str) -> LawDeclaration:
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read(), filename=path)
    found: dict[str, object] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if isinstance(t, ast.Name) and t.id in ("LEADER_FOLLOWER", "MEANING") and node.value:
                    found[t.id] = ast.literal_eval(node.value)
    lf, meaning = found.get("LEADER_FOLLOWER", False), found.get("MEANING", name)
    if not isinstance(lf, bool) or not isinstance(meaning, str):
        raise ValueError(f"{path}: LEADER_FOLLOWER must be True or False and MEANING a string")
    return LawDeclaration(name=name, leader_follower=lf, meaning=meaning)


@lru_cache(maxsize=1)
def declared() -> dict[str, LawDeclaration]:
    """Our laws by name, in name order."""
    out = {}
    for fn in sorted(os.listdir(LAWS_DIR)):
        if fn.endswith(".py") and not fn.startswith("_") and fn[:-3].isidentifier():
            out[fn[:-3]] = _declaration(fn[:-3], os.path.join(LAWS_DIR, fn))
    return out


def leader_follower(name: str) -> bool:
    """Whether law ``name`` (ours, or a user's ``module:function``) is a leader-follower law."""
    law = declared().get(name)
    return law is not None and law.leader_follower
