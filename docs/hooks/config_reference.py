"""mkdocs hook: the configuration reference page, generated from the configuration schema.

Keys, types and defaults come from the section dataclasses of :mod:`grancd.config` and from
:class:`grancd.SolverParams`; the allowed values come from the validators themselves: every key
is given a few out-of-range values and the page quotes what the error message says is allowed.
The `[solver]` and `[contact]` keys' units and meanings come with them from the native schema
(``grancd._core.solver_param_schema`` and ``contact_param_schema``, where each knob is declared
once); the keys that only the Python side reads are declared once too, with their unit and
meaning, as the fields of the section dataclasses (``grancd.config._declared``). The build fails
if a key has no unit and meaning.

``render()`` returns the page text (the docs test checks it); mkdocs adds it to the site as
``configuration.md`` without writing it into the source tree.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

from grancd import Config, ConfigError, SolverParams
from grancd.config import _SECTION_TYPES, PRESETS, SECTIONS

PAGE = "configuration.md"

#: Base of the probes: ranges that depend on another key are those of this preset.
PROBE_PRESET = "paper"

#: Out-of-range candidates per kind of default, in groups: within a group the first value that
#: is refused speaks for the group (so the validator of the native core, which sees a value
#: only after the Python type check let it through, is heard); a key's allowed range is what
#: the groups say.
_PROBES: dict[str, list[list[Any]]] = {
    "float": [[-1e300, 0.0], [1e300]],
    "int": [[0, -1], [2**40, 1]],
    "bool": [["not a boolean"]],
    "str": [["not a choice"]],
    "vector": [[[math.inf, 0.0], "not a list"]],
    "fractions": [["not a list"], [[2.0]]],
    "particles": [["not a list"], [[[0.1, 0.1, -1.0]]]],
}

_ALLOWED = re.compile(r"\(allowed: (.*)\)\s*$", re.S)


def schema() -> list[tuple[str, dataclasses.Field[Any]]]:
    """(dotted key, dataclass field) of every key, in file order."""
    rows = []
    for section in SECTIONS:
        cls = SolverParams if section == "solver" else _SECTION_TYPES[section]
        rows.extend((f"{section}.{f.name}", f) for f in dataclasses.fields(cls))
    return rows


def _default(field: dataclasses.Field[Any]) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    return None


def _kind(key: str, field: dataclasses.Field[Any]) -> str:
    if key == "packing.particles":
        return "particles"
    value = _default(field)
    if isinstance(value, tuple):
        return "vector" if key == "solver.gravity" else "fractions"
    annotation = str(field.type)
    for kind in ("bool", "int", "float", "str"):
        if isinstance(value, {"bool": bool, "int": int, "float": float, "str": str}[kind]):
            return kind
        if annotation.startswith(kind):
            return kind
    raise TypeError(f"no probes for `{key}` of type {annotation}")


_TYPE_NAMES = {
    "float": "number",
    "int": "integer",
    "bool": "boolean",
    "str": "string",
    "vector": "list of 2 numbers",
    "fractions": "list of numbers",
    "particles": "list of `[x, y, r]`",
}


def allowed(key: str, kind: str) -> str:
    """What the validators accept for ``key``, in their own words."""
    base = Config.preset(PROBE_PRESET)
    texts: list[str] = []
    for group in _PROBES[kind]:
        for value in group:
            try:
                base.with_overrides({key: value})
            except ConfigError as err:
                message = str(err)
                match = _ALLOWED.search(message)
                if f"`{key}" in message and match:
                    if match.group(1) not in texts:
                        texts.append(match.group(1))
                    break
    if not texts:
        return "any finite number" if kind == "float" else "any"
    return "; ".join(texts)


def _fmt(value: Any) -> str:
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple) and len(value) > 3:
        return f"{len(value)} rows"
    if isinstance(value, tuple):
        return "`[" + ", ".join(f"{v!r}" for v in value) + "]`"
    return f"`{value!r}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def native_entries() -> dict[str, tuple[str, str]]:
    """(unit, meaning) of every `[solver]` and `[contact]` key, from the native schema."""
    from grancd import _core

    return {
        f"{section}.{s['name']}": (s["unit"], s["doc"])
        for section, schema in (
            ("solver", _core.solver_param_schema()),
            ("contact", _core.contact_param_schema()),
        )
        for s in schema
    }


def python_entries() -> dict[str, tuple[str, str]]:
    """(unit, meaning) of the keys that only the Python side reads, from their declarations
    in :mod:`grancd.config` (the ``unit`` and ``doc`` metadata of each section field)."""
    return {
        key: (field.metadata["unit"], field.metadata["doc"])
        for key, field in schema()
        if "unit" in field.metadata
    }


def entries() -> dict[str, tuple[str, str]]:
    """(unit, meaning) of every key: the Python sections' and the native schema's."""
    return {**python_entries(), **native_entries()}


def check_keys() -> None:
    """Every key has a unit and a meaning, from exactly one of its two sources."""
    keys = [k for k, _ in schema()]
    python, native = python_entries(), native_entries()
    missing = [k for k in keys if k not in python and k not in native]
    twice = [k for k in python if k in native]
    if missing or twice:
        raise RuntimeError(
            f"configuration keys without a unit and meaning: {missing}; declared both in "
            f"grancd.config and in the native schema: {twice}"
        )


def render() -> str:
    """The Markdown text of the configuration reference."""
    check_keys()
    presets = {name: Config.preset(name).resolved() for name in PRESETS}
    out = [
        "# Configuration reference",
        "",
        "<!-- generated by docs/hooks/config_reference.py from the configuration schema -->",
        "",
        "Every key of a run configuration, by section (the TOML tables `[packing]` … "
        "`[analysis]`). *Default* is the value when neither the file nor its preset sets the "
        "key; *Allowed* quotes the validator (a value outside it is refused with a "
        "`grancd.ConfigError` that names the key, the value and this range, before any work "
        f"starts); where a range depends on another key it is shown for the `{PROBE_PRESET}` "
        "preset. Numbers must be finite. Keys of `[solver]` are the fields of "
        "`grancd.SolverParams` and are checked by the native core.",
        "",
        "Cross-checks between keys: `[packing]` needs `n` and `phi0`, or `particles` (and not "
        "both); `[loading]` needs at least one of `stop_phi`, `stop_strain`, "
        "`stop_wall_displacement`; `mesh.n_triangles` must lie in the range the mesher can reach "
        "with good quality for `mesh.n_boundary`; `packing.d_max ≥ packing.d_min`. "
        "How the configuration is layered over a preset is described in "
        "[the configuration tutorial](tutorials/compaction.md#configuration).",
        "",
    ]
    rows = schema()
    known = entries()
    for section in SECTIONS:
        out += [f"## [{section}]", ""]
        out += ["| key | type | default | allowed | unit | meaning |", "|---|---|---|---|---|---|"]
        for key, field in rows:
            if not key.startswith(section + "."):
                continue
            kind = _kind(key, field)
            unit, meaning = known[key]
            out.append(
                f"| `{key}` | {_TYPE_NAMES[kind]} | {_cell(_fmt(_default(field)))} | "
                f"{_cell(allowed(key, kind))} | {unit} | {_cell(meaning)} |"
            )
        out.append("")
    out += [
        "## Preset values",
        "",
        "The resolved value of every key that a preset sets differently from its default "
        "(`Config.preset(name).resolved()`; `grancd.Config.preset(name).dumps()` prints the whole "
        "file).",
        "",
        "| key | " + " | ".join(presets) + " |",
        "|---|" + "---|" * len(presets),
    ]
    for key, field in rows:
        values = [presets[name].get(key) for name in presets]
        if all(v == _default(field) for v in values):
            continue
        out.append(f"| `{key}` | " + " | ".join(_cell(_fmt(v)) for v in values) + " |")
    out.append("")
    return "\n".join(out)


def on_files(files: Any, config: Any) -> Any:
    """Add the generated page to the site (mkdocs ≥ 1.6)."""
    from mkdocs.structure.files import File

    files.append(File.generated(config, PAGE, content=render()))
    return files
