"""Before and after a tuning run: the followed response of the start and of the tuned design (simulated
sweeps as points, their linearized twins as lines) against each specification's envelope.  Draws what
it is given; computes nothing but the envelope's curves."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.output.plots.axes import bode_axes, legend_below

ENVELOPE_POINTS = 400
COLORS = ("tab:gray", "tab:blue")  # start, tuned
ENVELOPE_COLORS = ("tab:red", "tab:orange", "tab:purple")


def tune_figure(specs, curves, title: str) -> Figure:
    """`curves`: (label, FrequencyResponse, simulated?, "start" or "tuned") in drawing order."""
    fig = Figure(figsize=(7.5, 7.0))
    ax_a, ax_p = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    handles, labels = [], []
    for k, spec in enumerate(specs):
        lo, hi = spec.span_rad_s
        w = np.union1d(np.geomspace(lo, hi, ENVELOPE_POINTS), [p.omega_rad_s for p in spec.points])
        color = ENVELOPE_COLORS[k % len(ENVELOPE_COLORS)]
        for ax, names in ((ax_a, ("amplitude_min_db", "amplitude_max_db")), (ax_p, ("phase_min_deg", "phase_max_deg"))):
            for name in names:
                b = spec.bound_at(name, w)
                if np.isfinite(b).any():
                    (line,) = ax.plot(w, b, color=color, lw=1.1, ls="--")
        handles.append(line)
        labels.append(f"envelope: {spec.name}")
    for label, r, simulated, design in curves:
        color = COLORS[design == "tuned"]
        style = dict(marker="o", ms=3.5, lw=0.0) if simulated else dict(lw=1.2, alpha=0.9)
        (line,) = ax_a.plot(r.omega_rad_s, r.amplitude_db, color=color, **style)
        ax_p.plot(r.omega_rad_s, r.phase_deg, color=color, **style)
        handles.append(line)
        labels.append(label)
    bode_axes(ax_a, ax_p)
    ax_a.set_title(title, fontsize=9)
    legend_below(ax_p, handles, labels, ncol=2)
    fig.subplots_adjust(bottom=0.24, hspace=0.15)
    return fig


def response_of(grid, values, channel: str, source: str) -> FrequencyResponse:
    return FrequencyResponse.from_complex(np.asarray(grid, float), values, channel, source)
