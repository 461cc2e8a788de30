"""The linear plant model for other tools: continuous and sampled state-space matrices with the names
and units of every input, output and state, as .npz (numpy) and .mat (MATLAB, python-control).

Continuous: x' = A x + B u, y = C x + D u, what `gimbal linearize` computes (linear.linearize).
Sampled: the same plant seen by the 1 kHz controller, sampled every h with the current held (zero-order
hold) and applied after the computation delay d = m h + r (0 <= r < h), realized exactly as in
linear.loop.discrete_response (the modified z-transform) with the delayed demands as extra states:

    z_k = [x_k; u_{k-1}; ...; u_{k-m-1}],   x_{k+1} = Phi x_k + Gamma_0 u_{k-m} + Gamma_1 u_{k-m-1},

so C_d (zI - A_d)^-1 B_d + D_d is discrete_response's G(z) at every z (no delay: the plain ZOH model).

Keys in both files: A, B, C, D (continuous), Ad, Bd, Cd, Dd, Ts (s), delay_s, and the names and units
InputName, OutputName, StateName, InputUnit, OutputUnit, StateUnit, SampledStateName (MATLAB's ss
property names: `ss(A, B, C, D, 'StateName', StateName, ...)`), plus `about` (a line of provenance).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import scipy.io

from engine_gimbal.sim.io import replace_atomic
from engine_gimbal.sim.linear.loop import _hold
from engine_gimbal.sim.linear.statespace import StateSpace

OUTPUT_UNITS = {"x_p": "m", "x_l1": "m", "p_load": "Pa"}
INPUT_UNITS = {"current": "A"}
HYDRAULIC_UNITS = {"spool": "1", "spool_rate": "1/s", "p_a": "Pa", "p_b": "Pa"}


def state_units(ss: StateSpace, model: mujoco.MjModel) -> tuple[str, ...]:
    """The unit of each state: joint deflections m (slide) or rad (hinge), their rates per s, the
    hydraulic states' own."""
    out = []
    for name in ss.state_names:
        if name in HYDRAULIC_UNITS:
            out.append(HYDRAULIC_UNITS[name])
            continue
        kind, joint = name.split("_", 1)
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        base = "m" if model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_SLIDE else "rad"
        out.append(base if kind == "dq" else f"{base}/s")
    return tuple(out)


def sampled(ss: StateSpace, h: float, delay: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                    tuple[str, ...]]:
    """(A_d, B_d, C_d, D_d, state names) of the plant sampled every h with the current held and applied
    `delay` s after the sampling instant (see the module docstring)."""
    if ss.b.shape[1] != 1:
        raise ValueError(f"sampled model: expected one input, got {ss.b.shape[1]}")
    whole = int(np.floor(delay / h + 1e-12))
    rest = max(delay - whole * h, 0.0)
    phi, _ = _hold(ss.a, ss.b, h)
    after, gamma0 = _hold(ss.a, ss.b, h - rest)
    gamma1 = after @ _hold(ss.a, ss.b, rest)[1] if rest > 0.0 else np.zeros_like(gamma0)
    n, p = phi.shape[0], ss.c.shape[0]
    lags = whole + (1 if rest > 0.0 else 0)  # past demands held as states: u_{k-1} .. u_{k-lags}
    if lags == 0:
        return phi, gamma0, ss.c.copy(), ss.d.copy(), ss.state_names
    a = np.zeros((n + lags, n + lags))
    b = np.zeros((n + lags, 1))
    a[:n, :n] = phi
    a[n + 1:, n:n + lags - 1] = np.eye(lags - 1)  # the shift register u_{k-j} -> u_{k-j-1}
    b[n, 0] = 1.0  # u_k enters the register
    cols = {j: n + j - 1 for j in range(1, lags + 1)}  # state of u_{k-j}
    if whole == 0:
        b[:n] += gamma0
    else:
        a[:n, [cols[whole]]] += gamma0
    if rest > 0.0:
        a[:n, [cols[whole + 1]]] += gamma1
    c = np.zeros((p, n + lags))
    c[:, :n] = ss.c
    c[:, [cols[lags]]] += ss.d  # the feedthrough of the demand that is at the coil (zero for this plant)
    names = ss.state_names + tuple(f"u_lag{j}" for j in range(1, lags + 1))
    return a, b, c, np.zeros((p, 1)), names


def model_arrays(ss: StateSpace, model: mujoco.MjModel, h: float, delay: float, about: str) -> dict:
    """Everything both files hold (see the module docstring)."""
    ad, bd, cd, dd, names = sampled(ss, h, delay)
    units = state_units(ss, model)
    return {"A": ss.a, "B": ss.b, "C": ss.c, "D": ss.d, "Ad": ad, "Bd": bd, "Cd": cd, "Dd": dd,
            "Ts": np.float64(h), "delay_s": np.float64(delay),
            "InputName": np.array(ss.input_names, dtype=object), "OutputName": np.array(ss.output_names, dtype=object),
            "StateName": np.array(ss.state_names, dtype=object), "SampledStateName": np.array(names, dtype=object),
            "InputUnit": np.array([INPUT_UNITS[k] for k in ss.input_names], dtype=object),
            "OutputUnit": np.array([OUTPUT_UNITS[k] for k in ss.output_names], dtype=object),
            "StateUnit": np.array(units, dtype=object),
            "SampledStateUnit": np.array(units + ("A",) * (len(names) - len(units)), dtype=object),  # lags: current
            "about": about}


def write_npz(path: str | Path, arrays: dict) -> Path:
    """Atomically; strings as unicode arrays (np.load needs no pickle)."""
    plain = {k: (np.array([str(x) for x in v]) if isinstance(v, np.ndarray) and v.dtype == object else
                 np.array(v) if isinstance(v, str) else v) for k, v in arrays.items()}

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **plain)

    return replace_atomic(path, write, suffix=".npz")


def write_mat(path: str | Path, arrays: dict) -> Path:
    """Atomically, MATLAB 5 format; name lists become cell arrays of char."""
    return replace_atomic(path, lambda tmp: scipy.io.savemat(tmp, arrays, oned_as="column"), suffix=".mat")
