"""What every plot shares: a log-omega axis labelled at 1-2-5 in plain numbers, and legends outside the data."""

from __future__ import annotations

import math

from matplotlib.ticker import Formatter, Locator, LogLocator, NullFormatter

ONE_TWO_FIVE = (1.0, 2.0, 5.0)


class OneTwoFiveLocator(Locator):
    """Major ticks at 1, 2 and 5 times each power of ten inside the view (a log axis)."""

    def __call__(self):
        lo, hi = self.axis.get_view_interval()
        return self.tick_values(lo, hi)

    def tick_values(self, vmin, vmax):
        lo, hi = sorted((vmin, vmax))
        if not (lo > 0 and math.isfinite(lo) and math.isfinite(hi)):
            return []
        ticks = [m * 10.0 ** d for d in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
                 for m in ONE_TWO_FIVE]
        return [t for t in ticks if lo * (1 - 1e-9) <= t <= hi * (1 + 1e-9)]


class PlainFormatter(Formatter):
    """Tick labels as plain numbers: 20, 50, 100, 200, 0.5 (never 2x10^1)."""

    def __call__(self, x, pos=None):
        return f"{x:g}" if abs(x) < 1e6 else f"{x:.0e}"


def log_omega_axis(ax, label: str = "omega, rad/s") -> None:
    """A log x axis in rad/s with plain labels at 1-2-5 and unlabelled minor ticks at 1..9."""
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(OneTwoFiveLocator())
    ax.xaxis.set_major_formatter(PlainFormatter())
    ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=tuple(range(1, 10)), numticks=100))
    ax.xaxis.set_minor_formatter(NullFormatter())
    if label:
        ax.set_xlabel(label)


def bode_axes(ax_amplitude, ax_phase, amplitude_label: str = "amplitude, dB", phase_label: str = "phase, deg") -> None:
    """An amplitude axes above a phase one: their y labels, log omega axes with major and minor grids,
    the omega label under the lower one."""
    ax_amplitude.set_ylabel(amplitude_label)
    ax_phase.set_ylabel(phase_label)
    for ax in (ax_amplitude, ax_phase):
        log_omega_axis(ax, "")
        ax.grid(True, which="major", alpha=0.35)
        ax.grid(True, which="minor", alpha=0.12)
    ax_phase.set_xlabel("omega, rad/s")


def legend_right(ax, handles=None, labels=None, title: str | None = None, fontsize: float = 7.5):
    """The axes' legend to the right of it, top aligned (outside the data)."""
    kw = {} if handles is None else {"handles": handles, "labels": labels}
    return ax.legend(**kw, title=title, fontsize=fontsize, title_fontsize=fontsize, loc="upper left",
                     bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)


def legend_below(ax, handles, labels, title: str | None = None, fontsize: float = 7.5, ncol: int = 1):
    """A legend under the axes (below its x label), centred (outside the data)."""
    return ax.legend(handles, labels, title=title, fontsize=fontsize, title_fontsize=fontsize, loc="upper center",
                     bbox_to_anchor=(0.5, -0.2), borderaxespad=0.0, ncol=ncol, frameon=False)
