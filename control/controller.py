"""The combined controller of Fig. 12 and a plain proportional controller: the simulator's seam.

Signals (SI, arrays of shape (N,)): command X_c and rod position X_p in m, load pressure
P_L = P_A - P_B and supply pressure P_s in Pa; error e = X_c - X_p (m); output v (m). The simulator
turns v into valve current i = v K_o A_p / K_qi, so at null the rod velocity is K_o v and the rod
loop gain is K_o times the proportional factor. It calls ``step`` once per control cycle h
(default 1 ms) with x_p, p_load, p_supply sampled at the cycle, and holds v (zero-order hold).

Combined controller, placement "after_sum" (default, Fig. 12):

    v = G_n[ PID(e) + F(X_c) ] - DPF(P_L)

placement "error": the notch filters the error before the PID, and the feedforward bypasses it:

    v = PID(G_n[e]) + F(X_c) - DPF(P_L)

(the PID's band, taper and derivative then act on the filtered error). Missing blocks are
identities/zeros: no notch sections -> G_n = 1, no feedforward -> F = 0, no DPF -> 0.

``signals`` holds the named arrays of the last step (``SIGNAL_NAMES``); before the first step all
are zero. A gate that is not configured is NaN.
"""

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from ._checks import instance_array, instance_count, positive, real
from .dpf import DpfParams, DynamicPressureFeedback
from .errors import ParameterError
from .feedforward import InverseModelParams, VelocityFeedforwardParams, make_feedforward
from .notch import NotchNetwork, NotchSection
from .pid import NonlinearPid, PidParams

__all__ = [
    "SIGNAL_NAMES",
    "PLACEMENTS",
    "LinearResponse",
    "Controller",
    "CombinedController",
    "ProportionalController",
]

SIGNAL_NAMES = (
    "e",
    "p_term",
    "i_term",
    "d_term",
    "ff_term",
    "notch_in",
    "notch_out",
    "dpf_term",
    "gate_supply",
    "gate_stroke",
    "gate_error",
    "v",
)
PLACEMENTS = ("after_sum", "error")


@dataclass(frozen=True)
class LinearResponse:
    """Small-signal response of a controller, complex arrays over omega:

    v = error * e + command * X_c - load_pressure * P_L,
    with error in m/m, command (the feedforward path) in m/m, load_pressure in m/Pa.
    """

    error: np.ndarray
    command: np.ndarray
    load_pressure: np.ndarray


class Controller(Protocol):
    """Interface the simulator calls once per control cycle."""

    n_instances: int
    dt: float
    signals: dict[str, np.ndarray]

    def reset(self) -> None: ...

    def step(self, x_c, x_p, p_load, p_supply) -> np.ndarray: ...

    def linear_response(self, omega_rad_s, *, inner_band: bool = False,
                        error_amplitude_m=None) -> LinearResponse: ...


def _zero_signals(n: int) -> dict[str, np.ndarray]:
    return {name: np.zeros(n) for name in SIGNAL_NAMES}


class CombinedController:
    """Notch network + nonlinear PID + feedforward (+ optional DPF), Fig. 12.

    Parameters
    ----------
    pid : PidParams
    notch : sequence of NotchSection (may be empty)
    feedforward : VelocityFeedforwardParams, InverseModelParams or None
    dpf : DpfParams or None
    placement : "after_sum" (default) or "error"
    dt : control cycle h (s)
    n_instances : number N of independent instances
    """

    def __init__(
        self,
        pid: PidParams,
        notch: Sequence[NotchSection] = (),
        feedforward: VelocityFeedforwardParams | InverseModelParams | None = None,
        dpf: DpfParams | None = None,
        placement: str = "after_sum",
        dt: float = 0.001,
        n_instances: int = 1,
    ):
        if placement not in PLACEMENTS:
            raise ParameterError(f"notch placement must be one of {PLACEMENTS}, got {placement!r}")
        self.dt = positive(dt, "dt", " s")
        self.n_instances = instance_count(n_instances)
        self.placement = placement
        self.pid = NonlinearPid(pid, self.dt, self.n_instances)
        self.notch = NotchNetwork(notch, self.dt, self.n_instances)
        self.feedforward = None if feedforward is None else make_feedforward(feedforward, self.dt, self.n_instances)
        self.dpf = None if dpf is None else DynamicPressureFeedback(dpf, self.dt, self.n_instances)
        self.signals = _zero_signals(self.n_instances)

    def reset(self) -> None:
        """Return every block to its initial state and zero ``signals``."""
        for block in (self.pid, self.notch, self.feedforward, self.dpf):
            if block is not None:
                block.reset()
        self.signals = _zero_signals(self.n_instances)

    def step(self, x_c, x_p, p_load, p_supply) -> np.ndarray:
        """One control cycle: X_c (m), X_p (m), P_L (Pa), P_s (Pa), each shape (N,) -> v (m)."""
        n = self.n_instances
        x_c = instance_array(x_c, n, "command x_c")
        x_p = instance_array(x_p, n, "rod position x_p")
        e = x_c - x_p
        ff = self.feedforward.step(x_c) if self.feedforward is not None else np.zeros(n)
        if self.placement == "after_sum":
            pid = self.pid.step(e, p_supply, x_p)
            notch_in = pid + ff
            notch_out = self.notch.step(notch_in)
            u = notch_out
        else:
            notch_in = e
            notch_out = self.notch.step(e)
            u = self.pid.step(notch_out, p_supply, x_p) + ff
        dpf = self.dpf.step(p_load) if self.dpf is not None else np.zeros(n)
        v = u - dpf
        t = self.pid.terms
        self.signals = {
            "e": e,
            "p_term": t.p,
            "i_term": t.i,
            "d_term": t.d,
            "ff_term": ff,
            "notch_in": notch_in,
            "notch_out": notch_out,
            "dpf_term": dpf,
            "gate_supply": t.gate_supply,
            "gate_stroke": t.gate_stroke,
            "gate_error": t.gate_error,
            "v": v.copy(),
        }
        return v

    def linear_response(self, omega_rad_s, *, inner_band: bool = False, error_amplitude_m=None) -> LinearResponse:
        """Response with the integral gates of Eq. 23-24 open (=1).

        Small signal (``error_amplitude_m`` None): the Eq. 25 gate open, and ``inner_band`` uses the
        enlarged gain f_K K_p (|e| <= e_n), otherwise K_p.  ``error_amplitude_m`` (m, a scalar or one per
        omega): the error is a sine of that amplitude, and the PID's gain band and taper take their
        describing functions at the amplitude the PID sees (the error's, or |G_n| times it when the notch
        filters the error first, placement "error").
        """
        w = np.asarray(omega_rad_s, dtype=np.float64)
        gn = self.notch.frequency_response(w)
        amplitude = None
        if error_amplitude_m is not None:
            amplitude = np.asarray(error_amplitude_m, float) * (1.0 if self.placement == "after_sum" else np.abs(gn))
        pid = self.pid.frequency_response(w, inner_band=inner_band, amplitude_m=amplitude)
        ff = self.feedforward.frequency_response(w) if self.feedforward is not None else np.zeros(w.shape, complex)
        dpf = self.dpf.frequency_response(w) if self.dpf is not None else np.zeros(w.shape, complex)
        command = gn * ff if self.placement == "after_sum" else ff
        return LinearResponse(error=gn * pid, command=command, load_pressure=dpf)


class ProportionalController:
    """v = gain_factor * e, with the same interface as ``CombinedController``.

    Rod-loop gain K_o * gain_factor. p_load and p_supply are accepted and ignored; p_term = v,
    notch_in = notch_out = v (identity notch), other terms zero, gates NaN (not configured).
    """

    def __init__(self, gain_factor: float, dt: float = 0.001, n_instances: int = 1):
        self.gain_factor = real(gain_factor, "gain_factor")
        self.dt = positive(dt, "dt", " s")
        self.n_instances = instance_count(n_instances)
        self.signals = _zero_signals(self.n_instances)

    def reset(self) -> None:
        """Zero ``signals`` (the controller has no state)."""
        self.signals = _zero_signals(self.n_instances)

    def step(self, x_c, x_p, p_load=None, p_supply=None) -> np.ndarray:
        """One control cycle: X_c, X_p (m, shape (N,)) -> v (m)."""
        n = self.n_instances
        e = instance_array(x_c, n, "command x_c") - instance_array(x_p, n, "rod position x_p")
        v = self.gain_factor * e
        self.signals = {name: np.zeros(n) for name in SIGNAL_NAMES}
        for name in ("gate_supply", "gate_stroke", "gate_error"):
            self.signals[name][:] = np.nan
        self.signals["e"] = e
        for name in ("p_term", "notch_in", "notch_out", "v"):
            self.signals[name] = v.copy()
        return v

    def linear_response(self, omega_rad_s, *, inner_band: bool = False, error_amplitude_m=None) -> LinearResponse:
        """Constant gain from error at any amplitude (the controller is linear); nothing from command or
        load pressure."""
        w = np.asarray(omega_rad_s, dtype=np.float64)
        zero = np.zeros(w.shape, dtype=np.complex128)
        return LinearResponse(error=np.full(w.shape, self.gain_factor, dtype=np.complex128), command=zero, load_pressure=zero)
