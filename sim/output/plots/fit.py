"""The fit's figure: the measured response against the model at its start and as fitted, and the
normalized residual per frequency. Draws what a fit.estimate.FitResult holds.

Data are open markers (held-out frequencies filled, in their own colour), the fitted (simulated) model
a solid line through its points, the balanced loop at the start dashed; the residual panel shows the
amplitude and phase residuals over their noise levels, with the +-1 and +-2 bands.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from engine_gimbal.sim.fit.estimate import FitResult, deviations

DATA_COLOUR, HOLDOUT_COLOUR, FIT_COLOUR, START_COLOUR = "0.2", "tab:orange", "tab:red", "tab:blue"
MARKER = dict(ls="none", marker="o", ms=4.5, mew=0.9)


def fit_figure(result: FitResult, title: str) -> Figure:
    data = result.data
    w, fit, held = data.omega_rad_s, data.fitted, data.holdout
    phase = data.phase_deg
    fitted_db, fitted_deg = deviations(result.final.response, data.response)
    start_db, start_deg = deviations(result.start_response, data.response)
    noise = result.final.noise
    fig = Figure(figsize=(8.0, 8.2))
    ax_a, ax_p, ax_r = fig.subplots(3, 1, sharex=True, gridspec_kw=dict(height_ratios=(3, 3, 2)))
    for ax, measured, fitted, start in ((ax_a, data.amplitude_db, fitted_db, start_db), (ax_p, phase, fitted_deg, start_deg)):
        ax.plot(w, measured + start, ls="--", lw=1.1, color=START_COLOUR, label="balanced loop at the start")
        ax.plot(w, measured + fitted, lw=1.6, color=FIT_COLOUR, marker=".", ms=3, label="fitted (simulated sweeps)")
        ax.plot(w[fit], measured[fit], mfc="none", color=DATA_COLOUR, label="data (fitted)", **MARKER)
        if held.any():
            ax.plot(w[held], measured[held], mfc=HOLDOUT_COLOUR, color=HOLDOUT_COLOUR, label="data (held out)", **MARKER)
        ax.grid(True, which="both", alpha=0.3)
    ax_a.set_ylabel("amplitude, dB")
    ax_p.set_ylabel("phase, deg")
    ax_a.legend(loc="lower left", fontsize=8)
    for k, (values, scale, label, marker) in enumerate(((fitted_db, noise.amplitude_db, "amplitude", "o"),
                                                         (fitted_deg, noise.phase_deg, "phase", "s"))):
        z = values / scale
        ax_r.plot(w[fit], z[fit], ls="none", marker=marker, mfc="none", color=("tab:purple", "tab:green")[k],
                  label=f"{label} / {scale:.3g} {'dB' if k == 0 else 'deg'}")
        if held.any():
            ax_r.plot(w[held], z[held], ls="none", marker=marker, color=HOLDOUT_COLOUR)
    for level, alpha in ((1, 0.18), (2, 0.08)):
        ax_r.axhspan(-level, level, color="0.5", alpha=alpha, lw=0)
    ax_r.axhline(0.0, color="0.3", lw=0.8)
    ax_r.set_ylabel("residual / noise")
    ax_r.set_xlabel("omega, rad/s")
    ax_r.legend(loc="upper left", fontsize=8, ncol=2)
    ax_r.grid(True, which="both", alpha=0.3)
    ax_a.set_xscale("log")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
