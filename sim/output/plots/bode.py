"""Bode plots of sweep data: draw what they are given, compute nothing, pick no file names.

One column per meaning (sim.signals.CHANNEL_GROUPS): closed loop (X_p/X_c, X_L1/X_c, with -3 dB and
-90 deg marked), loop gain (the injected loop gain and the Eq. 30 open loop, with 0 dB and -180 deg
marked) and structure (X_L1/X_p); amplitude above phase.  Simulated: solid with markers; linearized
(at the sweep's amplitude): dashed; small-signal: dotted; one colour per channel from the catalogue, one
curve per amplitude of a family (paler for smaller ones).  The x axes are log omega labelled at 1-2-5 in plain
numbers; each legend sits below its column, outside the data.  Channels the caller left out (not valid
for the run) are not drawn: the column's legend names them.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.output.plots.axes import bode_axes, legend_below
from engine_gimbal.sim.signals import CHANNEL_GROUPS, channel

REFERENCE_LINES = {  # group -> (amplitude levels dB, phase levels deg): drawn thin, grey
    "closed loop": ((-3.0,), (-90.0,)),
    "loop gain": ((0.0,), (-180.0,)),
    "structure": ((0.0,), ()),
}
SATURATED_LABEL = "valve current beyond rated while measured"
DENSE_POINTS = 60  # above this many frequencies the simulated markers are drawn small


def _channel_style(name: str | None) -> tuple[str, str, str]:
    """(colour, label, group) of a channel from the catalogue; black, the raw name and the structure
    column for an unknown one."""
    try:
        c = channel(name)
        return c.colour, c.label, c.group
    except KeyError:
        return "black", str(name), "structure"


def _shade(colour: str, rank: int, curves: int) -> tuple:
    """The channel's colour for the rank-th of `curves` amplitudes (0: the largest, full colour; smaller
    ones paler)."""
    rgb = np.array(to_rgb(colour))
    mix = 0.0 if curves <= 1 else 0.6 * rank / (curves - 1)
    return tuple((1.0 - mix) * rgb + mix)


def _small_signal_once(responses: list[FrequencyResponse]) -> list[FrequencyResponse]:
    """The responses with each channel's small-signal curve kept once (it does not depend on the amplitude)."""
    seen, out = set(), []
    for r in responses:
        if r.source == "small_signal":
            if r.channel in seen:
                continue
            seen.add(r.channel)
        out.append(r)
    return out


def draw_bode(ax_amplitude, ax_phase, responses: list[FrequencyResponse]) -> None:
    """Amplitude (dB) and phase (deg) over log omega on the two axes; simulated solid with markers,
    linearized dashed, small-signal dotted (once per channel), one colour per channel (sim.signals),
    paler for the smaller amplitudes of a family."""
    curves = sorted({r.curve for r in responses}, key=_curve_order)
    for r in _small_signal_once(responses):
        base, label, _ = _channel_style(r.channel)
        colour = base if r.source == "small_signal" else _shade(base, curves.index(r.curve), len(curves))
        ms = 3.5 if r.omega_rad_s.size <= DENSE_POINTS else 1.8  # a dense grid: small markers, the dashes show
        style = {"simulated": dict(color=colour, lw=1.4, marker="o", ms=ms),
                 "small_signal": dict(color=colour, lw=0.9, ls=":")}.get(r.source, dict(color=colour, lw=1.1, ls="--"))
        at = f", {r.curve}" if len(curves) > 1 and r.source != "small_signal" else ""
        ax_amplitude.plot(r.omega_rad_s, r.amplitude_db, label=f"{label} ({r.source}{at})", **style)
        if r.phase_deg is not None:
            ax_phase.plot(r.omega_rad_s, r.phase_deg, label=f"{label} ({r.source}{at})", **style)
    bode_axes(ax_amplitude, ax_phase)


def _curve_order(curve: str) -> tuple:
    """Largest amplitude first: '2 deg' before '0.5 deg'; unknown and scheduled ones last."""
    try:
        return (0, -float(curve.split()[0]))
    except (ValueError, IndexError):
        return (1, 0.0)


def _reference_lines(ax_a, ax_p, group: str) -> None:
    amplitudes, phases = REFERENCE_LINES.get(group, ((), ()))
    for level in amplitudes:
        ax_a.axhline(level, color="0.35", lw=0.8, ls=":", zorder=1)
    lo, hi = ax_p.get_ylim()
    for level in phases:
        for turn in range(-3, 4):  # the same phase one or more turns away, if the curves reach it
            y = level + 360.0 * turn
            if turn == 0 or lo <= y <= hi:
                ax_p.axhline(y, color="0.35", lw=0.8, ls=":", zorder=1)
    ax_p.set_ylim(lo, hi)


def _mark_saturated(ax, omegas) -> Line2D | None:
    """Red triangles along the bottom of an amplitude panel at the frequencies measured with the valve
    saturated; the handle for the legend."""
    if not omegas:
        return None
    (line,) = ax.plot(list(omegas), [0.03] * len(omegas), ls="none", marker="^", ms=6, color="crimson",
                      transform=ax.get_xaxis_transform(), clip_on=False, label=SATURATED_LABEL)
    return line


def bode_figure(responses: list[FrequencyResponse], title: str = "", left_out: dict | None = None,
                saturated: tuple[float, ...] = ()) -> Figure:
    """Three Bode columns by meaning (see the module docstring), amplitude over phase: six axes.
    left_out: channel -> why it is not drawn (named in its column's legend); saturated: frequencies
    (rad/s) measured with the valve current beyond its rating, marked on every amplitude panel."""
    left_out = left_out or {}
    groups = list(CHANNEL_GROUPS)
    fig = Figure(figsize=(16.0, 7.8), layout="constrained")
    axes = fig.subplots(2, len(groups), sharex="col", squeeze=False)
    omega = [w for r in responses for w in r.omega_rad_s]
    for col, group in enumerate(groups):
        ax_a, ax_p = axes[0, col], axes[1, col]
        mine = [r for r in responses if _channel_style(r.channel)[2] == group]
        draw_bode(ax_a, ax_p, mine)
        ax_a.set_title(CHANNEL_GROUPS[group], fontsize=10)
        if omega:
            lo, hi = min(omega), max(omega)
            pad = 1.15 if hi / lo > 1.5 else 1.5  # a one-frequency sweep still gets labelled ticks around it
            ax_a.set_xlim(lo / pad, hi * pad)
        _reference_lines(ax_a, ax_p, group)
        handles, labels = ax_a.get_legend_handles_labels()
        mark = _mark_saturated(ax_a, saturated)
        if mark is not None:
            handles, labels = handles + [mark], labels + [SATURATED_LABEL]
        gone = [f"{_channel_style(ch)[1]}: {why}" for ch, why in left_out.items() if _channel_style(ch)[2] == group]
        if not mine:
            ax_a.text(0.5, 0.5, "not measured in this run", transform=ax_a.transAxes, ha="center", color="0.4")
        note = "\n".join(["not drawn:"] + gone) if gone else None
        if handles or note:
            legend_below(ax_p, handles, labels, title=note)
    if title:
        fig.suptitle(f"{title}\nsimulated: solid with markers; linearized at the sweep's amplitude (harmonic "
                     "balance): dashed; small-signal (at rest): dotted", fontsize=10)
    return fig
