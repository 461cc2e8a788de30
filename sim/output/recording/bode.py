"""Bode data in a recording: the exact values as scalars over omega (a sequence timeline in milli-rad/s)
and the same curves drawn over log10(omega) with a 1-2-5 grid (Rerun's plot view has no log axis)."""

from __future__ import annotations

import numpy as np

from engine_gimbal.sim.output.recording.stream import OMEGA_TIMELINE, Recording
from engine_gimbal.sim.signals import channel

_LOG_X = 100.0  # bode_log drawing: x = 100 log10(omega / (rad/s)), one decade = 100 units
_DB_Y = -2.0  # y = -2 amplitude_db (image y points down)
_DEG_Y = -0.5  # y = -0.5 phase_deg


def _rgb(name: str | None) -> tuple[int, int, int]:
    try:
        return channel(name).rgb
    except KeyError:
        return (0, 0, 0)


def _grid_lines(omega: np.ndarray, y_lo: float, y_hi: float, y_step: float, y_scale: float, unit: str):
    """Grid strips and labelled tick points for a bode_log panel (drawing coordinates)."""
    lo, hi = np.floor(np.log10(omega.min())), np.ceil(np.log10(omega.max()))
    strips, ticks, labels = [], [], []
    y0, y1 = y_scale * y_lo, y_scale * y_hi
    for dec in np.arange(lo, hi + 1):
        for m in (1, 2, 5):
            w = m * 10.0**dec
            if 10**lo <= w <= 10**hi:
                x = _LOG_X * np.log10(w)
                strips.append([[x, y0], [x, y1]])
                ticks.append([x, max(y0, y1) + 6])
                labels.append(f"{w:g}")
    x0, x1 = _LOG_X * lo, _LOG_X * hi
    for y in np.arange(y_lo, y_hi + 0.5 * y_step, y_step):
        strips.append([[x0, y_scale * y], [x1, y_scale * y]])
        ticks.append([x0 - 12, y_scale * y])
        labels.append(f"{y:g}")
    ticks.append([x1 + 10, max(y0, y1) + 6])
    labels.append("omega, rad/s")
    ticks.append([x0 - 12, min(y0, y1) - 6])
    labels.append(unit)
    return strips, ticks, labels


def curve_key(r) -> str:
    """The entity-path part of a row's command amplitude: '0.5deg', 'scheduled', or 'all' when unknown."""
    fixed = r.fixed_amplitude_deg
    if fixed is not None:
        return f"{fixed:g}deg"
    return "scheduled" if r.amplitude_deg is not None else "all"


def log_bode(rec: Recording, rows) -> tuple[list[str], list[str]]:
    """Sweep rows (FrequencyResponse) as scalars over omega (exact values) and as curves over
    log10(omega) (the readable view), one set per command amplitude; returns the bode/ entity paths of
    the scalars and the amplitudes' path parts (curve_key), largest amplitude first."""
    curves = []
    for r in rows:
        if curve_key(r) not in curves:
            curves.append(curve_key(r))
    logged = []
    for key in curves:
        logged += _log_curve(rec, [r for r in rows if curve_key(r) == key], key)
    return logged, curves


def _log_curve(rec: Recording, rows, key: str) -> list[str]:
    """The Bode data of one command amplitude under bode/<key>/ and bode_log/<key>/."""
    rr = rec.rr
    logged = []
    for r in rows:
        omega = np.asarray(r.omega_rad_s, float)
        index = [rr.TimeColumn(OMEGA_TIMELINE, sequence=np.round(1000 * omega).astype(np.int64))]
        colour = np.array(_rgb(r.channel), np.uint8)
        dim = {"simulated": colour, "linearized": (0.55 * colour + 0.45 * 255).astype(np.uint8)}.get(
            r.source, (0.3 * colour + 0.7 * 255).astype(np.uint8))
        for quantity, values in (("amplitude_db", r.amplitude_db), ("phase_deg", r.phase_deg)):
            if values is None:
                continue
            path = f"bode/{key}/{r.channel}/{quantity}/{r.source}"
            with rec.part(path):
                rec.stream.log(path, rr.SeriesLines(names=f"{r.channel} {r.source} {r.curve}, {quantity}", colors=[dim]),
                               static=True)
                rec.stream.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values, float)))
                logged.append(path)
            scale = _DB_Y if quantity == "amplitude_db" else _DEG_Y
            panel = "amplitude" if quantity == "amplitude_db" else "phase"
            where = f"bode_log/{key}/{panel}/{r.channel}/{r.source}"
            with rec.part(where):
                pts = np.column_stack([_LOG_X * np.log10(omega), scale * np.asarray(values, float)])
                rec.stream.log(where, rr.LineStrips2D([pts], colors=[dim], radii=[0.8 if r.source == "simulated" else 0.4],
                                                      labels=[f"{r.channel} ({r.source})"], show_labels=False),
                               static=True)
                if r.source == "simulated":
                    rec.stream.log(f"{where}/points", rr.Points2D(pts, colors=[dim], radii=[1.5]), static=True)
    with rec.part(f"bode_log/{key} grid"):
        omega_all = np.concatenate([np.asarray(r.omega_rad_s, float) for r in rows])
        for panel, quantity, step, scale, unit in (("amplitude", "amplitude_db", 10.0, _DB_Y, "dB"),
                                                   ("phase", "phase_deg", 90.0, _DEG_Y, "deg")):
            vals = np.concatenate([np.asarray(getattr(r, quantity), float) for r in rows
                                   if getattr(r, quantity) is not None])
            lo, hi = step * np.floor(vals.min() / step), step * np.ceil(vals.max() / step)
            strips, ticks, labels = _grid_lines(omega_all, lo, hi, step, scale, unit)
            rec.stream.log(f"bode_log/{key}/{panel}/grid", rr.LineStrips2D(strips, colors=[[150, 150, 150, 120]],
                                                                          radii=[0.2], draw_order=-10.0), static=True)
            rec.stream.log(f"bode_log/{key}/{panel}/grid/ticks", rr.Points2D(ticks, radii=[0.01], labels=labels,
                                                                            colors=[[200, 200, 200]], show_labels=True),
                           static=True)
    return logged
