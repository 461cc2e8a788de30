"""A response against its specification's envelope: amplitude above phase over log omega, the bounds
drawn where they apply (interpolated in log omega as the check does), failed points marked red.
Draws what it is given (frequency.spec's check), computes nothing but the envelope's curves."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.spec import SpecCheck
from engine_gimbal.sim.output.plots.axes import bode_axes, legend_below

ENVELOPE_POINTS = 400  # the envelope's curves drawn on this many log-spaced frequencies


def spec_figure(check: SpecCheck, response: FrequencyResponse, title: str) -> Figure:
    spec = check.spec
    fig = Figure(figsize=(7.5, 7.0))
    ax_a, ax_p = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    lo, hi = spec.span_rad_s
    w = np.geomspace(lo, hi, ENVELOPE_POINTS)
    w = np.union1d(w, [p.omega_rad_s for p in spec.points])
    for ax, (lower, upper), values in (
            (ax_a, ("amplitude_min_db", "amplitude_max_db"), response.amplitude_db),
            (ax_p, ("phase_min_deg", "phase_max_deg"), response.phase_deg)):
        for name, side in ((lower, "below"), (upper, "above")):  # triangles point into the allowed side
            b = spec.bound_at(name, w)
            if np.isfinite(b).any():
                ax.plot(w, b, color="tab:red", lw=1.2, ls="--")
            for p in spec.points:
                if name in p.bounds:
                    ax.plot([p.omega_rad_s], [p.bounds[name]], "v" if side == "above" else "^", color="tab:red", ms=5)
        if values is not None:
            ax.plot(response.omega_rad_s, values, color="tab:blue", lw=1.4, marker="o", ms=3)
        key, margin = ("amplitude_db", "amplitude_margin_db") if ax is ax_a else ("phase_deg", "phase_margin_deg")
        pts = [(c.omega_rad_s, getattr(c, key)) for c in check.points
               if getattr(c, margin) is not None and getattr(c, margin) < 0.0]
        if pts:
            ax.plot(*zip(*pts), "x", color="tab:red", ms=8, mew=2)
    bode_axes(ax_a, ax_p)
    ax_a.set_title(title, fontsize=9)
    handles = [Line2D([], [], color="tab:blue", marker="o", ms=3), Line2D([], [], color="tab:red", ls="--"),
               Line2D([], [], color="tab:red", marker="x", ls="", mew=2)]
    legend_below(ax_p, handles, [response.label(), "the specification's envelope", "outside the envelope"], ncol=3)
    fig.subplots_adjust(bottom=0.17, hspace=0.15)
    return fig
