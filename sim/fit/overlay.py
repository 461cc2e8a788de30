"""The updated model as a configuration overlay (`--config FILE` of every plant command, sim.overlay): the
values the fit started from above the defaults and the model file, then the fitted ones, each with its
provenance in comments (where it came from; for a fitted value its standard error, start and bounds).
"""

from __future__ import annotations

from engine_gimbal.sim.fit.estimate import FitResult
from engine_gimbal.sim.overlay import Overlay


def overlay_text(result: FitResult, carried: dict, header: list[str], preset: str | None) -> str:
    """The overlay: `header` lines as comments; `carried` the values set above the defaults and the model
    file that the fit started from ({name: (value, layer)}); the controller preset (the config's
    [control] preset) when one was named; then the fitted values."""
    out = Overlay(list(header))
    if preset is not None:
        out.put("control.preset", preset, ["the controller preset the data were fitted with"])
    fitted = {f.name for f in result.free}
    for name, (value, layer) in carried.items():
        if name not in fitted:
            out.put(name, value, [f"from {layer}, held fixed in the fit"])
    for f, value, sigma in zip(result.free, result.estimate, result.sigma):
        rel = f" ({100 * sigma / abs(value):.3g} %)" if value else ""
        unit = "" if f.unit == "-" else f" {f.unit}"
        out.put(f.name, float(value),
                [f"fitted: {value:.6g} +- {sigma:.3g}{unit}{rel} (1 sigma); start {f.start:.6g}, bounds "
                 f"{f.lower:.6g} .. {f.upper:.6g} ({f.bounds_from})"])
    return out.text()
