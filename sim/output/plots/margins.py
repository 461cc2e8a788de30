"""The loop gain with its margins marked: a Nichols chart and a loop-gain Bode plot.  Draw what they
are given (loop responses and their margins, `linear.margins`), compute nothing but unit conversions.

Marks: the critical point (-180 deg, 0 dB); each phase crossing (square) with its gain margin drawn
from the curve to 0 dB; each gain crossing (circle) with its phase margin drawn from the curve to
-180 deg; the composite modes (triangles, the notches' gain stabilization).  One colour per source.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from engine_gimbal.sim.linear.loopgain import LoopResponse
from engine_gimbal.sim.linear.margins import LoopMargins
from engine_gimbal.sim.output.plots.axes import bode_axes, legend_below

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def _curve(resp: LoopResponse, loop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = resp.gain[:, loop, loop]
    return resp.omega_rad_s, 20 * np.log10(np.abs(g)), np.degrees(np.unwrap(np.angle(g)))


def _wrap_near(phase_deg: float, centre: float = -180.0) -> float:
    """A phase moved by whole turns to within 180 deg of `centre` (where the Nichols chart looks)."""
    return phase_deg - 360.0 * np.round((phase_deg - centre) / 360.0)


def nichols_figure(entries: list[tuple[LoopResponse, LoopMargins]], title: str, loop: int = 0) -> Figure:
    """Amplitude (dB) over phase (deg) of each loop response, the margins marked; the phase axis
    spans -360 .. 0 deg around the critical point (each curve shifted by whole turns to sit there)."""
    fig = Figure(figsize=(7.5, 6.0))
    ax = fig.add_subplot(1, 1, 1)
    handles, labels = [], []
    for k, (resp, m) in enumerate(entries):
        c = COLOURS[k % len(COLOURS)]
        _, db, ph = _curve(resp, loop)
        shift = 360.0 * np.round((np.median(ph[np.abs(db) < 20]) + 180.0) / 360.0) if np.any(np.abs(db) < 20) else 0.0
        (line,) = ax.plot(ph - shift, db, color=c, lw=1.3)
        handles.append(line)
        labels.append(resp.source)
        for x in m.phase_crossings:
            p = _wrap_near(x.phase_deg)
            ax.plot([p], [x.amplitude_db], "s", color=c, ms=5)
            ax.plot([p, p], [x.amplitude_db, 0.0], color=c, lw=0.9, ls=":")
            ax.annotate(f"GM {x.margin:.1f} dB\n{x.omega_rad_s:.1f} rad/s", (p, x.amplitude_db), fontsize=6.5,
                        color=c, xytext=(4 - 62 * k, -14), textcoords="offset points",
                        ha="left" if k == 0 else "right")  # sources' labels on either side of the -180 deg line
        for x in m.gain_crossings:
            p = _wrap_near(x.phase_deg)
            ax.plot([p], [0.0], "o", color=c, ms=5)
            ax.plot([-180.0, p], [0.0, 0.0], color=c, lw=2.0, alpha=0.5)
            ax.annotate(f"PM {x.margin:.1f} deg\n{x.omega_rad_s:.1f} rad/s", (p, 0.0), fontsize=6.5, color=c,
                        xytext=(4, 4 + 22 * k), textcoords="offset points")
        for g in m.mode_gains:
            ax.plot([_wrap_near(g.phase_deg)], [g.amplitude_db], "^", color=c, ms=5)
    ax.plot([-180.0], [0.0], "P", color="black", ms=8)
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.axvline(-180.0, color="grey", lw=0.6)
    ax.set_xlim(-360.0, 0.0)
    ax.set_xticks(np.arange(-360.0, 1.0, 45.0))
    lo = min((float(np.min(_curve(r, loop)[1])) for r, _ in entries), default=-40.0)
    ax.set_ylim(max(lo, -60.0) - 3.0, 40.0)
    ax.set_xlabel("loop phase, deg")
    ax.set_ylabel("loop amplitude, dB")
    ax.grid(True, alpha=0.3)
    ax.set_title(title, fontsize=9)
    marks = [ax.plot([], [], "s", color="black")[0], ax.plot([], [], "o", color="black")[0],
             ax.plot([], [], "^", color="black")[0], ax.plot([], [], "P", color="black")[0]]
    legend_below(ax, handles + marks, labels + ["phase crossing (gain margin)", "gain crossing (phase margin)",
                                                "composite mode", "critical point"], ncol=2)
    fig.subplots_adjust(bottom=0.3)
    return fig


def loop_bode_figure(entries: list[tuple[LoopResponse, LoopMargins]], title: str, loop: int = 0) -> Figure:
    """Amplitude and phase of each loop response over log omega, with 0 dB and -180 deg, the margins
    drawn at their crossings and the composite modes marked."""
    fig = Figure(figsize=(7.5, 7.0))
    ax_a, ax_p = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    handles, labels = [], []
    for k, (resp, m) in enumerate(entries):
        c = COLOURS[k % len(COLOURS)]
        w, db, ph = _curve(resp, loop)
        (line,) = ax_a.plot(w, db, color=c, lw=1.3)
        ax_p.plot(w, ph, color=c, lw=1.3)
        handles.append(line)
        labels.append(resp.source)
        for x in m.phase_crossings:
            ax_a.plot([x.omega_rad_s] * 2, [x.amplitude_db, 0.0], color=c, lw=1.6, alpha=0.6)
            ax_a.plot([x.omega_rad_s], [x.amplitude_db], "s", color=c, ms=4)
            ax_p.plot([x.omega_rad_s], [x.phase_deg], "s", color=c, ms=4)
            ax_a.annotate(f"{x.margin:.1f} dB", (x.omega_rad_s, x.amplitude_db), fontsize=6.5, color=c,
                          xytext=(3, -10 - 9 * k), textcoords="offset points")
        for x in m.gain_crossings:
            level = x.phase_deg - x.margin  # the -180 + 360 k line nearest the curve
            ax_p.plot([x.omega_rad_s] * 2, [x.phase_deg, level], color=c, lw=1.6, alpha=0.6)
            ax_p.plot([x.omega_rad_s], [x.phase_deg], "o", color=c, ms=4)
            ax_a.plot([x.omega_rad_s], [0.0], "o", color=c, ms=4)
            ax_p.annotate(f"{x.margin:.1f} deg", (x.omega_rad_s, x.phase_deg), fontsize=6.5, color=c,
                          xytext=(3, 4 + 9 * k), textcoords="offset points")
        for g in m.mode_gains:
            ax_a.plot([g.omega_rad_s], [g.amplitude_db], "^", color=c, ms=5)
    phases = np.concatenate([_curve(r, loop)[2] for r, _ in entries])
    for level in np.arange(-180.0 + 360.0 * np.ceil((phases.min() + 180.0) / 360.0), phases.max() + 1.0, 360.0):
        ax_p.axhline(level, color="grey", lw=0.6)
    ax_a.axhline(0.0, color="grey", lw=0.6)
    bode_axes(ax_a, ax_p, "loop amplitude, dB", "loop phase, deg")
    lo = min(r.omega_rad_s[0] for r, _ in entries)
    hi = max(r.omega_rad_s[-1] for r, _ in entries)
    for ax in (ax_a, ax_p):
        ax.set_xlim(lo / 1.05, hi * 1.05)
    ax_a.set_title(title, fontsize=9)
    marks = [ax_a.plot([], [], "s", color="black")[0], ax_a.plot([], [], "o", color="black")[0],
             ax_a.plot([], [], "^", color="black")[0]]
    legend_below(ax_p, handles + marks, labels + ["phase crossing (gain margin)", "gain crossing (phase margin)",
                                                  "composite mode"], ncol=2)
    fig.subplots_adjust(bottom=0.22, hspace=0.15)
    return fig
