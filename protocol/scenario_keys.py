"""The reference of every scenario key, made from the schema itself (zswarm.protocol.scenario), so
that it cannot drift from what `zswarm check` and `zswarm run` accept.

    zswarm keys > docs/scenario-keys.md

A test checks that the committed file is what this prints.
"""
from __future__ import annotations

from zswarm.protocol import scenario as scn

_BOUNDS = {scn.positive: "> 0", scn.non_negative: ">= 0", scn.unit_interval: "in [0, 1]"}
_KINDS = {"vec2": "[x, y] (numbers)", "tables": "array of tables", "table": "table",
          "float": "number", "int": "integer", "bool": "boolean", "str": "string",
          "any": "any TOML value"}


def _default(spec: scn.F) -> str:
    if spec.default is scn.REQUIRED:
        return "required"
    if spec.default is None:
        return "unset"
    if spec.kind == "str" or spec.kind == "enum":
        return f'"{spec.default}"'
    if isinstance(spec.default, bool):
        return str(spec.default).lower()
    return str(spec.default)


def _kind(spec: scn.F) -> str:
    if spec.kind == "enum":
        return "one of " + ", ".join(f'"{c}"' for c in spec.choices)
    return _KINDS.get(spec.kind, spec.kind)


def _rows(schema: dict, prefix: str):
    for name, spec in schema.items():
        key = f"{prefix}{name}"
        if spec.sub is not None:
            if spec.kind == "tables":
                yield key, "array of tables", _default(spec), ""
                yield from _rows(spec.sub, f"{key}.N.")
            else:
                yield from _rows(spec.sub, f"{key}.")
            continue
        yield key, _kind(spec), _default(spec), _BOUNDS.get(spec.check, "")


def reference() -> str:
    lines = ["# Scenario keys", "",
             "Every key a scenario file may hold (and `--set KEY=VALUE` may override), made from",
             "the schema in `protocol/scenario.py` by `zswarm keys`. `N` is an index from 0 into an",
             "array of tables (`--set robots.2.start_m=[1,2]`). A key not listed here is an error",
             "that names it. Units are in the names (`_m`, `_s`, `_rad`, `_mps`, `_ms`).", "",
             "| key | type | default | bound |", "| --- | --- | --- | --- |"]
    lines += [f"| `{k}` | {t} | {d} | {b} |" for k, t, d, b in _rows(scn.SCHEMA, "")]
    return "\n".join(lines) + "\n"
