"""Margins as table rows (quantity, value, note) for the command line and the report, in edge units."""

from __future__ import annotations

import numpy as np

from engine_gimbal.sim.linear.margins import LoopMargins, Margins


def _at(w: float) -> str:
    return f"at {w:.2f} rad/s"


def margins_rows(m: Margins, lm: LoopMargins | None = None) -> list[tuple[str, str, str]]:
    """One loop's margins (default: the first) as rows (quantity, value, note)."""
    lm = m.loops[0] if lm is None else lm
    lo, hi = m.band_rad_s
    band = f"within {lo:g}-{hi:g} rad/s"
    rows = []
    gm, pm = lm.gain_margin, lm.phase_margin
    rows.append(("lowest gain margin", "none" if gm is None else f"{gm.margin:.2f} dB",
                 f"no phase crossing {band}" if gm is None else _at(gm.omega_rad_s)))
    for k, c in enumerate(lm.phase_crossings, start=1):
        rows.append((f"  phase crossing {k}", f"{c.margin:.2f} dB", f"{_at(c.omega_rad_s)}, phase {c.phase_deg:.1f} deg"))
    rows.append(("lowest phase margin", "none" if pm is None else f"{pm.margin:.2f} deg",
                 f"no gain crossing {band}" if pm is None else _at(pm.omega_rad_s)))
    for k, c in enumerate(lm.gain_crossings, start=1):
        rows.append((f"  gain crossing {k}", f"{c.margin:.2f} deg", _at(c.omega_rad_s)))
    dm = lm.delay_margin_s
    rows.append(("delay margin", "none" if dm is None else f"{1e3 * dm:.2f} ms",
                 "min PM/omega over the gain crossings"))
    rows.append(("modulus margin 1/max|S|", f"{lm.modulus_margin:.4f} (max|S| {-lm.modulus_margin_db:.2f} dB)",
                 _at(lm.modulus_omega_rad_s)))
    glo, ghi = lm.disk_gain_range_db
    rows.append(("disk margin alpha (balanced)", f"{lm.disk_alpha:.4f}",
                 f"{_at(lm.disk_omega_rad_s)}: gain {glo:.2f} .. {'+inf' if not np.isfinite(ghi) else f'+{ghi:.2f}'} dB"
                 f" with phase +-{lm.disk_phase_deg:.2f} deg"))
    for g in lm.mode_gains:
        rows.append((f"loop gain at mode {g.omega_rad_s:.2f} rad/s", f"{g.amplitude_db:.2f} dB",
                     f"zeta {g.zeta:.4f}, {g.margin_db:.2f} dB below 0 dB, phase {g.phase_deg:.1f} deg"))
    return rows


def format_rows(rows: list[tuple[str, str, str]], indent: str = "  ") -> str:
    width = max(len(r[0]) for r in rows)
    vw = max(len(r[1]) for r in rows)
    return "\n".join(f"{indent}{a:<{width}}  {b:>{vw}}  {c}" for a, b, c in rows) + "\n"
