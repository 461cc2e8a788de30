"""A robustness study's response bands against its specification: amplitude above phase over log omega,
the 5-95 % band shaded, the median solid, the nominal plant dashed, the specification's bounds in red
(interpolated in log omega as the check does).  Draws what it is given (the study's percentiles)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from engine_gimbal.sim.frequency.spec import Specification
from engine_gimbal.sim.output.plots.axes import legend_right, log_omega_axis

ENVELOPE_POINTS = 400


def bands_figure(omega_rad_s, bands: dict, nominal, spec: Specification | None, title: str, channel: str) -> Figure:
    """bands: {percentile: (amplitude_db, phase_deg)} with 5, 50 and 95; nominal: (amplitude_db, phase_deg)."""
    w = np.asarray(omega_rad_s, float)
    fig = Figure(figsize=(8.5, 7.0))
    axes = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for k, (ax, unit, bounds) in enumerate(zip(axes, ("amplitude, dB", "phase, deg"),
                                                (("amplitude_min_db", "amplitude_max_db"),
                                                 ("phase_min_deg", "phase_max_deg")))):
        if bands:
            ax.fill_between(w, bands[5.0][k], bands[95.0][k], color="tab:blue", alpha=0.25, lw=0,
                            label="5-95 % of the samples")
            ax.plot(w, bands[50.0][k], color="tab:blue", lw=1.5, marker="o", ms=3, label="median")
        ax.plot(w, nominal[k], color="black", lw=1.0, ls="--", label="nominal plant")
        if spec is not None:
            lo, hi = spec.span_rad_s
            we = np.union1d(np.geomspace(lo, hi, ENVELOPE_POINTS), [p.omega_rad_s for p in spec.points])
            for name in bounds:
                b = spec.bound_at(name, we)
                if np.isfinite(b).any():
                    ax.plot(we, b, color="tab:red", lw=1.2, ls="--", label="specification" if name == bounds[0]
                            or not np.isfinite(spec.bound_at(bounds[0], we)).any() else None)
                for p in spec.points:
                    if name in p.bounds:
                        ax.plot([p.omega_rad_s], [p.bounds[name]], "v" if name.endswith("max_db") or
                                name.endswith("max_deg") else "^", color="tab:red", ms=5)
        log_omega_axis(ax)
        ax.set_ylabel(f"{channel} {unit}")
        ax.grid(True, which="major", alpha=0.4)
        legend_right(ax)
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    return fig
