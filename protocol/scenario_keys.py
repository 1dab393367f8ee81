"""The reference of every scenario key and a JSON Schema of the scenario, made from the
schema itself (zswarm.protocol.scenario) and the meanings beside it
(zswarm.protocol.scenario_meanings), so that neither can drift from what `zswarm check` and
`zswarm run` accept.

    zswarm keys > docs/scenario-keys.md
    zswarm keys --json-schema > docs/scenario.schema.json

A test regenerates both and fails if they differ from the committed files.
"""
from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from typing import Any

from zswarm.protocol import scenario as scn
from zswarm.protocol import schema as sch
from zswarm.protocol.scenario_meanings import MEANINGS, unit_of

_BOUNDS: dict[Any, str] = {sch.positive: "> 0", sch.non_negative: ">= 0", sch.non_positive: "<= 0",
           sch.unit_interval: "in [0, 1]", sch.share: "in (0, 1]"}
_KINDS = {"vec2": "[x, y] (numbers)", "tables": "array of tables", "table": "table",
          "float": "number", "int": "integer", "bool": "boolean", "str": "string",
          "any": "any TOML value"}


def _default(spec: sch.F) -> str:
    if spec.default is sch.REQUIRED:
        return "required"
    if spec.default is None:
        return "unset"
    if spec.kind == "str" or spec.kind == "enum":
        return f'"{spec.default}"'
    if isinstance(spec.default, bool):
        return str(spec.default).lower()
    return str(spec.default)


def _kind(spec: sch.F) -> str:
    if spec.kind == "enum":
        return "one of " + ", ".join(f'"{c}"' for c in spec.choices)
    return _KINDS.get(spec.kind, spec.kind)


def _rows(schema: Mapping[str, sch.F], prefix: str) -> Iterator[tuple[str, str, str, str]]:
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


def keys() -> list[str]:
    """Every key of the schema, dotted, ``N`` for an index into an array of tables."""
    return [k for k, *_ in _rows(scn.SCHEMA, "")]


def reference() -> str:
    lines = ["# Scenario keys", "",
             "Every key a scenario file may hold (and `--set KEY=VALUE` may override), made from",
             "the schema in `protocol/scenario.py` and the meanings in",
             "`protocol/scenario_meanings.py` by `zswarm keys`. `N` is an index from 0 into an",
             "array of tables (`--set robots.2.start_m=[1,2]`). A key not listed here is an error",
             "that names it. For editors: `docs/scenario.schema.json` (`zswarm keys --json-schema`).",
             "", "| key | type | unit | default | bound | meaning |",
             "| --- | --- | --- | --- | --- | --- |"]
    lines += [f"| `{k}` | {t} | {unit_of(k)} | {d} | {b} | {MEANINGS.get(k, '')} |"
              for k, t, d, b in _rows(scn.SCHEMA, "")]
    return "\n".join(lines) + "\n"


_JSON_TYPES: dict[str, dict[str, Any]] = {
               "float": {"type": "number"}, "int": {"type": "integer"}, "bool": {"type": "boolean"},
               "str": {"type": "string"}, "any": {},
               "vec2": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}}


def _json_of(spec: sch.F, key: str) -> dict[str, Any]:
    if spec.kind in ("table", "tables"):
        sub = spec.sub or {}
        prefix = f"{key}.N." if spec.kind == "tables" else f"{key}."
        obj: dict[str, Any] = {"type": "object", "additionalProperties": False,
               "properties": {name: _json_of(s, prefix + name) for name, s in sub.items()}}
        required = [name for name, s in sub.items() if s.default is sch.REQUIRED]
        if required:
            obj["required"] = required
        out: dict[str, Any] = {"type": "array", "items": obj} if spec.kind == "tables" else obj
    elif spec.kind == "enum":
        out = {"enum": list(spec.choices)}
    else:
        out = dict(_JSON_TYPES[spec.kind])
    bounds: dict[Any, dict[str, int]] = {sch.positive: {"exclusiveMinimum": 0},
                                         sch.non_negative: {"minimum": 0},
                                         sch.non_positive: {"maximum": 0},
                                         sch.unit_interval: {"minimum": 0, "maximum": 1},
                                         sch.share: {"exclusiveMinimum": 0, "maximum": 1}}
    bound = bounds.get(spec.check, {})
    if spec.kind == "vec2" and bound:
        out["items"] = {**out["items"], **bound}
    else:
        out.update(bound)
    text = MEANINGS.get(key, "")
    unit = unit_of(key)
    if text:
        out["description"] = text + (f" [{unit}]" if unit else "")
    if spec.default not in (sch.REQUIRED, None) and spec.kind not in ("table",):
        out["default"] = spec.default
    return out


def json_schema() -> str:
    """A JSON Schema (draft 2020-12) of a scenario file, for editors (TOML language
    servers such as taplo and Even Better TOML read JSON Schemas)."""
    root = _json_of(sch.F("table", sub=scn.SCHEMA), "")
    root["properties"] = {k: _json_of(s, k) for k, s in scn.SCHEMA.items()}
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema",
              "title": "zswarm scenario", **root}
    return json.dumps(schema, indent=2) + "\n"
