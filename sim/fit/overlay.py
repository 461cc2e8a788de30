"""The updated model as a configuration overlay (`--config FILE` of every plant command): the values the
fit started from above the defaults and the model file, then the fitted ones, each with its provenance
in comments (where it came from; for a fitted value its standard error, start and bounds).

Dotted names map onto TOML tables the way the configuration reads them (sim.config): `hydraulics.x` is
key x of [hydraulics], `control.presets.paper.notch.0.zeta_d` key zeta_d of
[control.presets.paper.notch.0], and a model value `model.custom.x` key x of [model.custom].
"""

from __future__ import annotations

import math

from engine_gimbal.sim.fit.estimate import FitResult


def _toml_number(value) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"an overlay value: expected a finite number, got {x!r}")
    return repr(x)


def _split(name: str) -> tuple[str, str]:
    table, _, key = name.rpartition(".")
    return table, key


def overlay_text(result: FitResult, carried: dict, header: list[str], preset: str | None) -> str:
    """The overlay: `header` lines as comments; `carried` the values set above the defaults and the model
    file that the fit started from ({name: (value, layer)}); the controller preset (the config's
    [control] preset) when one was named; then the fitted values."""
    entries: dict[str, dict[str, tuple[str, list[str]]]] = {}

    def put(name: str, text: str, notes: list[str]) -> None:
        table, key = _split(name)
        entries.setdefault(table, {})[key] = (text, notes)

    if preset is not None:
        put("control.preset", f'"{preset}"', ["the controller preset the data were fitted with"])
    fitted = {f.name for f in result.free}
    for name, (value, layer) in carried.items():
        if name not in fitted:
            put(name, _toml_number(value), [f"from {layer}, held fixed in the fit"])
    for f, value, sigma in zip(result.free, result.estimate, result.sigma):
        rel = f" ({100 * sigma / abs(value):.3g} %)" if value else ""
        unit = "" if f.unit == "-" else f" {f.unit}"
        put(f.name, _toml_number(float(value)),
            [f"fitted: {value:.6g} +- {sigma:.3g}{unit}{rel} (1 sigma); start {f.start:.6g}, bounds "
             f"{f.lower:.6g} .. {f.upper:.6g} ({f.bounds_from})"])
    lines = [f"# {h}" if h else "#" for h in header]
    for table in sorted(entries, key=lambda t: (t.startswith("model"), t)):
        lines += ["", f"[{table}]"]
        for key, (text, notes) in entries[table].items():
            lines += [f"# {n}" for n in notes] + [f"{key} = {text}"]
    return "\n".join(lines) + "\n"
