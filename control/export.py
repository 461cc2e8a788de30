"""The controller as the firmware needs it: every discrete coefficient at the control period, as a
plain dict (JSON) and as a C header.

What is exported is read off the controller the simulator builds (``build_controller``), so the
firmware runs the same numbers as the simulation.  Biquads are rows ``[b0, b1, b2, a1, a2]`` of

    y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] - a1 y[n-1] - a2 y[n-2]    (a0 = 1)

in any direct form.  The block diagram and each block's rules (Eq. 20-27, Fig. 12-13):

* notch network (Eq. 20): a cascade of biquads, starting from rest; placement "after_sum" filters
  PID + feedforward, "error" filters the error before the PID;
* PID (Eq. 21-25): P = f_K K_p e while |e| <= e_n, else K_p e; I = K_in S with S[k+1] = S[k] + g[k] e[k] h
  (forward Euler, the gate g = supply x stroke x taper multiplies the increment and holds S when
  closed); D: a first-order section on e, starting in the steady state of its first sample;
* feedforward (Eq. 26/27): a biquad cascade on X_c, steady start;
* DPF (Fig. 13): a first-order section on P_L, steady start, subtracted;
* output v (m of rod command); the valve current is i = current_per_metre v (the plant's scaling,
  added by the caller that knows the plant).

Floats are written with 17 significant digits (repr), so the header and JSON hold the exact doubles.
"""

from __future__ import annotations

import math

import numpy as np

from .derivative import derivative_sos
from .presets import ControllerSpec, build_controller

FORMAT_VERSION = 1


def _rows(sos: np.ndarray) -> list[list[float]]:
    """sos rows [b0, b1, b2, 1, a1, a2] -> [[b0, b1, b2, a1, a2], ...] (a0 = 1 dropped)."""
    return [[float(r[0]), float(r[1]), float(r[2]), float(r[4]), float(r[5])] for r in np.asarray(sos).reshape(-1, 6)]


def controller_coefficients(spec: ControllerSpec, dt: float) -> dict:
    """Every coefficient of the preset's controller at the control period dt (s); SI, see the module
    docstring for the difference equations."""
    ctrl = build_controller(spec, n_instances=1, dt=dt)
    out = {"format_version": FORMAT_VERSION, "preset": spec.name, "kind": spec.kind, "dt_s": float(dt),
           "open_loop_gain_rad_s": spec.open_loop_gain_rad_s}
    if spec.kind == "proportional":
        out["proportional_factor"] = float(spec.proportional_factor)
        return out
    p = spec.pid
    pid = {"k_p": p.k_p, "f_k": p.f_k, "e_n_m": p.e_n_m, "k_i_per_s": p.k_i_per_s,
           "integral_rule": "forward_euler: I = k_i S; S += gate e dt",
           "derivative_sos": _rows(derivative_sos(p.k_d_s, p.tau_d_s, dt)) if p.k_d_s > 0.0 else [],
           "gates": {"supply_limit_pa": None if p.p_supply_nominal_pa is None else p.supply_fraction * p.p_supply_nominal_pa,
                     "stroke_limit_m": None if p.stroke_max_m is None else p.stroke_fraction * p.stroke_max_m,
                     "taper_a_m": p.taper_a_m, "taper_b_m": p.taper_b_m}}
    out.update({"notch_placement": spec.notch_placement, "notch_sos": _rows(ctrl.notch.sos), "pid": pid,
                "feedforward_sos": [] if ctrl.feedforward is None else _rows(ctrl.feedforward.sos),
                "dpf_sos": [] if ctrl.dpf is None else _rows(ctrl.dpf.sos)})
    return out


def _c(x) -> str:
    if x is None:
        return "NAN"
    x = float(x)
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(x)


def _name(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).upper()


def c_header(coefficients: dict, extra: dict | None = None, comment: str = "") -> str:
    """A C99 header of `coefficients` (controller_coefficients' dict): one `static const double` per
    number, biquad arrays [n][5] = {b0, b1, b2, a1, a2}, counts as #defines.  `extra`: further named
    doubles (the current scaling, the delay)."""
    c = coefficients
    guard = f"GIMBAL_CONTROLLER_{_name(c['preset'])}_H"
    lines = [f"/* {comment or 'gimbal export'}: controller preset {c['preset']!r} at dt = {c['dt_s']!r} s.",
             " * Biquads: y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] - a1 y[n-1] - a2 y[n-2], rows {b0, b1, b2, a1, a2}.",
             " * See control/export.py for the block diagram and each block's rule. SI units. */",
             f"#ifndef {guard}", f"#define {guard}", "#include <math.h>", "",
             f"#define GIMBAL_FORMAT_VERSION {c['format_version']}",
             f"static const double gimbal_dt_s = {_c(c['dt_s'])};",
             f"static const double gimbal_open_loop_gain_rad_s = {_c(c['open_loop_gain_rad_s'])};"]
    for key, value in (extra or {}).items():
        lines.append(f"static const double gimbal_{key} = {_c(value)};")
    if c["kind"] == "proportional":
        lines += [f"static const double gimbal_proportional_factor = {_c(c['proportional_factor'])};"]
    else:
        lines.append(f"#define GIMBAL_NOTCH_AFTER_SUM {1 if c['notch_placement'] == 'after_sum' else 0}")
        for name, rows in (("notch", c["notch_sos"]), ("feedforward", c["feedforward_sos"]), ("dpf", c["dpf_sos"]),
                           ("pid_derivative", c["pid"]["derivative_sos"])):
            lines.append(f"#define GIMBAL_{name.upper()}_SECTIONS {len(rows)}")
            if rows:
                body = ", ".join("{" + ", ".join(_c(v) for v in r) + "}" for r in rows)
                lines.append(f"static const double gimbal_{name}_sos[{len(rows)}][5] = {{{body}}};")
        pid = c["pid"]
        for key in ("k_p", "f_k", "e_n_m", "k_i_per_s"):
            lines.append(f"static const double gimbal_pid_{key} = {_c(pid[key])};")
        lines.append("/* the integral gates' limits (Eq. 23-25); NAN: the gate is not configured (open) */")
        for key, value in pid["gates"].items():
            lines.append(f"static const double gimbal_pid_gate_{key} = {_c(value)};")
    lines += ["", f"#endif /* {guard} */", ""]
    return "\n".join(lines)
