"""The text of a configuration overlay (`--config FILE` of every plant command), with provenance in
comments: dotted values and whole tables.

Dotted names map onto TOML tables the way the configuration reads them (sim.config): `hydraulics.x` is
key x of [hydraulics], `control.presets.paper.notch.0.zeta_d` key zeta_d of
[control.presets.paper.notch.0], and a model value `model.custom.x` key x of [model.custom].  A whole
table (`Overlay.table`, such as a complete controller preset) is written as TOML tables and arrays of
tables under its dotted name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def toml_value(value) -> str:
    """A TOML scalar: an int, a float written exactly (repr), a string, a bool, or a list of them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"an overlay value: expected a finite number, got {x!r}")
    return repr(x)


@dataclass
class Overlay:
    """An overlay being written: header comment lines, dotted values with their notes, whole tables."""

    header: list[str] = field(default_factory=list)
    values: dict = field(default_factory=dict)  # table -> {key: (text, notes)}
    tables: list = field(default_factory=list)  # (dotted name, table dict, notes)

    def put(self, name: str, value, notes: list[str] = ()) -> None:
        table, _, key = name.rpartition(".")
        self.values.setdefault(table, {})[key] = (toml_value(value), list(notes))

    def table(self, name: str, table: dict, notes: list[str] = ()) -> None:
        self.tables.append((name, table, list(notes)))

    def text(self) -> str:
        lines = [f"# {h}" if h else "#" for h in self.header]
        for table in sorted(self.values, key=lambda t: (t.startswith("model"), t)):
            lines += ["", f"[{table}]"]
            for key, (text, notes) in self.values[table].items():
                lines += [f"# {n}" for n in notes] + [f"{key} = {text}"]
        for name, table, notes in self.tables:
            lines += [""] + [f"# {n}" for n in notes]
            lines += _table_lines(name, table, array=False)
        return "\n".join(lines) + "\n"


def _table_lines(name: str, table: dict, array: bool) -> list[str]:
    """[name] (or [[name]]) with its scalars, then its sub-tables and arrays of tables."""
    lines = [f"[[{name}]]" if array else f"[{name}]"]
    subs = []
    for key, value in table.items():
        if isinstance(value, dict):
            subs.append((key, value, False))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            subs += [(key, v, True) for v in value]
        else:
            lines.append(f"{key} = {toml_value(value)}")
    for key, value, is_array in subs:
        lines += [""] + _table_lines(f"{name}.{key}", value, is_array)
    return lines
