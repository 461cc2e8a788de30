"""Harmonic balance: the sampled rod loop linearized at the amplitudes it runs at.

At one frequency the loop is driven by a command sine (or, to measure the loop gain, by a current sine
added to the controller's output, as the sweep's injection twin does).  Every amplitude-dependent element
is replaced by its describing function at the amplitude of its own input:

    command rate limit    at the command X_c             control.describing.rate_limiter (outside the loop)
    Eq. 21 gain band,     at the error e the PID sees    control.describing.gain_band, error_taper
    Eq. 25 taper
    coil current limit    at the current demand          hydraulics.describing.current_saturation
    valve orifice law     at the spool and load-pressure hydraulics.describing.valve (two inputs and
                          sines                          their phase)
    seal friction         at the rod velocity            hydraulics.describing.seal_friction
    bearing friction      at the gimbal rate             hydraulics.describing.friction

The loop is then linear -- the plant's own linearization (linear.linearize.LinearPlant) at those
coefficients, sampled with the computation delay and closed by the controller (linear.loop) -- and its
phasors give new amplitudes.  The balance repeats until the amplitudes that set the describing functions
are the ones the loop produces (relative change below BALANCE_TOL), relaxed geometrically so that it
settles.  It starts from the small-signal loop and follows the solution connected to it.  Nothing here
knows the plant's transfer functions: it works from the linearized model and the describing functions.

Phasors are first harmonics (complex amplitudes of sin(omega t)), SI units.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, is_dataclass

import numpy as np
from scipy.special import j1

from engine_gimbal.control import build_controller
from engine_gimbal.control.describing import error_taper, gain_band, rate_limiter
from engine_gimbal.hydraulics.describing import ValveGains, current_saturation, friction, seal_friction, valve
from engine_gimbal.sim.linear.linearize import LinearPlant
from engine_gimbal.sim.linear.loop import SampledPlant
from engine_gimbal.sim.plant.setup import Setup

BALANCE_TOL = 1e-7  # largest relative change of an amplitude (and change of the valve's phase, rad) at the end
MAX_ITERATIONS = 400
RELAXATION = (0.5, 0.25, 0.1)  # fraction of a step taken; the next one when an iteration stops shrinking its change
_FLOOR = 1e-300


def gimbal_sine_fundamental(amplitude_rad: float, arm_m: float) -> float:
    """Amplitude (m) of the first harmonic of the sweep's command R sin(theta_a sin omega t): 2 R J_1(theta_a)."""
    return float(2.0 * arm_m * j1(amplitude_rad))


def injection_amplitude(arm_m: float, amplitude_rad, current_per_metre: float):
    """The current-injection twin's amplitude (A) for a command amplitude (rad of gimbal angle): what a rod
    error R sin(theta_a) would ask of the controller's proportional path."""
    return arm_m * np.sin(amplitude_rad) * current_per_metre


@dataclass(frozen=True)
class Amplitudes:
    """First-harmonic amplitudes (peaks) that set the describing functions, SI: floats, or arrays of one
    shape (one entry per frequency) inside `QuasiLinearLoop.balance_many`."""

    command_m: float  # X_c after the rate limiter
    error_m: float  # e = X_c - X_p
    current_a: float  # the current demand (controller plus injection) the coil's limit clips
    spool: float  # spool opening
    load_pressure_pa: float  # P_L = P_A - P_B
    load_pressure_phase_rad: float  # of P_L against the spool
    rod_velocity_m_s: float
    gimbal_rate_rad_s: float

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Gains:
    """The describing functions at a set of amplitudes: the command's rate limit (complex, limited over
    asked), the PID's proportional gain (v/e) and integral factor (Eq. 25; 1 open), the coil's current
    limit, the valve's load-flow coefficients, and the frictions as viscous damping (N s/m on the rod,
    N m s on the gimbal).  proportional and integral are None for a preset without a PID.  Numbers, or
    arrays of one shape as the amplitudes they are taken at."""

    command: complex
    proportional: float | None
    integral: float | None
    current: float
    valve: ValveGains
    seal_damping_n_s_m: float
    bearing_damping_n_m_s: float

    def as_dict(self) -> dict:
        return {"command_gain": float(abs(self.command)), "command_phase_deg": float(np.degrees(np.angle(self.command))),
                "proportional": self.proportional, "integral": self.integral, "current": float(self.current),
                "flow_gain_m3_s": float(self.valve.flow_gain), "flow_pressure_m3_s_pa": float(self.valve.flow_pressure),
                "seal_damping_n_s_m": float(self.seal_damping_n_s_m),
                "bearing_damping_n_m_s": float(self.bearing_damping_n_m_s)}


@dataclass(frozen=True)
class Balance:
    """The loop at one frequency once balanced: the amplitudes, their describing functions, the phasors
    (x_c after the limiter, error, current demand, every plant output) and the loop gain at the plant input
    L = -(controller's current) / (coil current demand), all at the final describing functions."""

    omega_rad_s: float
    amplitudes: Amplitudes
    gains: Gains
    phasors: dict  # name -> complex phasor (m, A, Pa, m/s, rad/s)
    loop_gain: complex
    iterations: int
    converged: bool
    residual: float  # the last relative change of the amplitudes

    def as_dict(self) -> dict:
        """A flat record of numbers (run.json): omega, converged (1/0), iterations, residual, the
        amplitudes and the gains."""
        return {"omega_rad_s": self.omega_rad_s, "converged": 1 if self.converged else 0,
                "iterations": self.iterations, "residual": self.residual, **self.amplitudes.as_dict(),
                **self.gains.as_dict()}


class QuasiLinearLoop:
    """The sampled rod loop of a setup with its describing functions: the small-signal loop, the loop
    linearized at given amplitudes (`respond`) and balanced at a drive (`balance`, `balance_many`,
    `channels`, `loop_gain`).  `plant` is the setup's linearization (linear.linearize.linear_plant),
    computed once."""

    def __init__(self, setup: Setup, plant: LinearPlant):
        self.setup, self.plant = setup, plant
        self.hydraulics, self.load = setup.hydraulics, setup.config.load
        self.h = setup.config.simulation.control_period
        self.delay = setup.config.control_delay
        self.current_per_metre = setup.current_per_metre
        self.rate_limit = setup.config.command.rate_limit
        self.controller = build_controller(setup.preset, n_instances=1, dt=self.h)
        self._pid = setup.preset.pid
        self._with_amplitudes = plant.state_space_at()  # its B and C (all outputs) hold at any gains

    # ---- the loop at given describing functions ----------------------------------------------------

    def small_signal_gains(self) -> Gains:
        """The describing functions at vanishing amplitude: inside the gain band, every gate open, no
        limit reached, the valve at its null point, no friction (its slope at rest is left out, as in the
        small-signal plant)."""
        pid = self._pid
        return Gains(1.0 + 0j, None if pid is None else pid.f_k * pid.k_p, None if pid is None else 1.0, 1.0,
                     self.plant.valve, 0.0, 0.0)

    def plant_response(self, omega, gains: Gains) -> dict:
        """The sampled plant's outputs (OUTPUTS then AMPLITUDE_OUTPUTS, per A of coil current demand) at
        each omega (rad/s, an array (k,)), linearized at `gains` (fields numbers, or one per omega): name
        -> complex array (k,)."""
        ss = self._with_amplitudes
        a = self.plant.a_at_many(gains.valve, gains.seal_damping_n_s_m, gains.bearing_damping_n_m_s)
        sampled = SampledPlant.of(a, ss.b[:, 0], self.h, self.delay)
        return dict(zip(ss.output_names, sampled.response(ss.c, ss.d[:, 0], omega)))

    def respond(self, omega, gains: Gains, error_amplitude_m, command=0j, injection=0j) -> tuple[dict, np.ndarray]:
        """Phasors of the loop linearized at `gains` (the PID's at `error_amplitude_m`, m; None: small
        signal), driven by the command phasor X_c (m, after the limiter) and a current phasor added to the
        controller's output (A); and the loop gain at the plant input.  At each omega (rad/s, an array
        (k,)); the gains, amplitude and drives numbers or one per omega; the results arrays (k,)."""
        omega = np.atleast_1d(np.asarray(omega, float))
        g = self.plant_response(omega, gains)
        c = self.controller.linear_response(omega, error_amplitude_m=error_amplitude_m)
        k, n_s = self.current_per_metre, gains.current
        loop = k * n_s * (c.error * g["x_p"] + c.load_pressure * g["p_load"])
        demand = (k * (c.error + c.command) * command + injection) / (1.0 + loop)
        out = {name: g[name] * n_s * demand for name in g}
        x_c = np.broadcast_to(np.asarray(command, complex), omega.shape)
        out.update(x_c=x_c, error=x_c - out["x_p"], current=demand, current_controller=demand - injection)
        return out, loop

    def gains_at(self, amps: Amplitudes, command_gain=1.0 + 0j) -> Gains:
        """The describing functions at a set of amplitudes (numbers, or arrays of one shape: so are the
        gains, command_gain broadcast to it)."""
        hyd, pid, load = self.hydraulics, self._pid, self.load
        p_a, p_b = self.plant.rest_pressures
        shape = np.shape(amps.error_m)
        bearing = (friction(amps.gimbal_rate_rad_s, load.bearing_torque, load.bearing_breakaway_ratio,
                            load.bearing_stribeck_velocity, load.bearing_coulomb_velocity)
                   if load.bearing_torque > 0.0 else np.zeros(shape))
        return Gains(np.broadcast_to(np.asarray(command_gain, complex), shape),
                     None if pid is None else gain_band(amps.error_m, pid.k_p, pid.f_k, pid.e_n_m),
                     None if pid is None or pid.taper_a_m is None else error_taper(amps.error_m, pid.taper_a_m,
                                                                                     pid.taper_b_m),
                     current_saturation(amps.current_a, hyd),
                     valve(amps.spool, amps.load_pressure_pa, amps.load_pressure_phase_rad, hyd, p_a, p_b),
                     seal_friction(amps.rod_velocity_m_s, hyd), bearing)

    @staticmethod
    def amplitudes_of(phasors: dict) -> Amplitudes:
        """The amplitudes the describing functions read, from the loop's phasors (numbers or arrays)."""
        spool, p_l = phasors["spool"], phasors["p_load"]
        both = (np.abs(spool) > 0.0) & (np.abs(p_l) > 0.0)
        phase = np.where(both, np.angle(p_l / np.where(both, spool, 1.0)), 0.5 * np.pi)
        return Amplitudes(np.abs(phasors["x_c"]), np.abs(phasors["error"]), np.abs(phasors["current"]), np.abs(spool),
                          np.abs(p_l), phase, np.abs(phasors["rod_velocity"]), np.abs(phasors["gimbal_rate"]))

    # ---- the balance --------------------------------------------------------------------------------

    def balance(self, omega: float, command_m: float = 0.0, injection_a: float = 0.0) -> Balance:
        """The loop at omega (rad/s) balanced under a command sine of amplitude command_m (m, before the
        rate limiter) and/or a current sine injection_a (A) added to the controller's output."""
        return self.balance_many(omega, command_m, injection_a)[0]

    def balance_many(self, omega, command_m=0.0, injection_a=0.0) -> tuple[Balance, ...]:
        """`balance` at each of omega (rad/s, an array), command_m (m) and injection_a (A) numbers or one
        per omega.  The frequencies iterate together, each with its own relaxation, stall count and
        convergence, and a converged one stops changing: each balance is the one found alone.

        The iteration: from the small-signal loop's amplitudes, the describing functions at the amplitudes
        give the loop's new ones; it ends when they change by less than BALANCE_TOL, else steps a fraction
        RELAXATION[level] towards them (geometrically), the level rising when 20 iterations in a row do not
        bring the change 0.1 % below its smallest yet."""
        omega = np.atleast_1d(np.asarray(omega, float))
        command = np.broadcast_to(np.asarray(command_m, float), omega.shape)
        injection = np.broadcast_to(np.asarray(injection_a, float), omega.shape)
        command_gain = np.asarray(rate_limiter(command, omega, self.rate_limit), complex)  # 1 with no command
        x_c = command_gain * command
        amps = self.amplitudes_of(self.respond(omega, self.small_signal_gains(), None, x_c, injection)[0])
        level, stalled = np.zeros(omega.shape, int), np.zeros(omega.shape, int)
        change, best = np.full(omega.shape, np.inf), np.full(omega.shape, np.inf)
        iterations, done = np.zeros(omega.shape, int), np.zeros(omega.shape, bool)
        for iteration in range(1, MAX_ITERATIONS + 1):
            live = np.flatnonzero(~done)
            if live.size == 0:
                break
            old = take(amps, live)
            gains = self.gains_at(old, command_gain[live])
            new = self.amplitudes_of(self.respond(omega[live], gains, old.error_m, x_c[live], injection[live])[0])
            iterations[live] = iteration
            change[live] = now = amplitude_change(old, new)
            converged = now < BALANCE_TOL
            shrank = now < best[live] * 0.999
            stall = np.where(shrank, 0, stalled[live] + 1)
            slower = ~shrank & (stall >= 20) & (level[live] + 1 < len(RELAXATION))
            level[live] += slower
            stalled[live] = np.where(slower, 0, stall)
            best[live] = np.where(shrank | slower, now, best[live])
            stepped = relaxed_step(old, new, np.asarray(RELAXATION)[level[live]])
            amps = put(put(amps, live, stepped), live[converged], take(new, converged))
            done[live] = converged
        gains = self.gains_at(amps, command_gain)
        phasors, loop = self.respond(omega, gains, amps.error_m, x_c, injection)
        final = self.amplitudes_of(phasors)
        return tuple(Balance(float(w), entry(final, k), entry(gains, k),
                             {name: complex(v[k]) for name, v in phasors.items()}, complex(loop[k]),
                             int(iterations[k]), bool(change[k] < BALANCE_TOL), float(change[k]))
                     for k, w in enumerate(omega))

    def channels(self, omega, command_m, injection_a=None) -> tuple[dict, tuple[Balance, ...], tuple[Balance, ...]]:
        """The sweep's channels over omega (rad/s) from the balanced loop: command_m (m, before the limiter;
        a scalar or one per omega) drives x_p, x_l1, structural and open_loop (ratios to the limited
        command, as the sweep measures them); open_loop_direct is the loop gain balanced under the current
        sine injection_a (A, a scalar or one per omega) when given, else at the command's balance.
        Returns the channels and the command's and the injection's balances."""
        omega = np.atleast_1d(np.asarray(omega, float))
        driven = self.balance_many(omega, command_m)
        x_p = np.array([b.phasors["x_p"] / b.phasors["x_c"] for b in driven])
        x_l1 = np.array([b.phasors["x_l1"] / b.phasors["x_c"] for b in driven])
        injected = () if injection_a is None else self.balance_many(omega, 0.0, injection_a)
        direct = np.array([b.loop_gain for b in (injected or driven)])
        out = {"x_p": x_p, "x_l1": x_l1, "structural": x_l1 / x_p, "open_loop": x_p / (1.0 - x_p),
               "open_loop_direct": direct}
        return out, driven, injected

    def loop_gain(self, omega, command_m) -> np.ndarray:
        """The loop gain at the plant input over omega (rad/s), each frequency balanced under the command
        sine of amplitude command_m (m, before the rate limiter; a scalar or one per omega): the loop a
        margin is read from at that command amplitude."""
        return np.array([b.loop_gain for b in self.balance_many(omega, command_m)])


_MAGNITUDES = ("command_m", "error_m", "current_a", "spool", "load_pressure_pa", "rod_velocity_m_s", "gimbal_rate_rad_s")


def amplitude_change(old: Amplitudes, new: Amplitudes):
    """The largest relative change of an amplitude (log ratio), or of the valve's phase (rad); one per
    entry of batched amplitudes."""
    logs = [np.abs(np.log(np.maximum(getattr(new, k), _FLOOR) / np.maximum(getattr(old, k), _FLOOR)))
            for k in _MAGNITUDES]
    turn = np.abs(np.angle(np.exp(1j * (new.load_pressure_phase_rad - old.load_pressure_phase_rad))))
    return np.maximum(np.max(logs, axis=0), turn)


def relaxed_step(old: Amplitudes, new: Amplitudes, step) -> Amplitudes:
    """A geometric step from old towards new (the phase along the shorter arc); `step` a number or one per
    entry of batched amplitudes."""
    values = {k: np.exp((1.0 - step) * np.log(np.maximum(getattr(old, k), _FLOOR))
                        + step * np.log(np.maximum(getattr(new, k), _FLOOR))) for k in _MAGNITUDES}
    turn = np.angle(np.exp(1j * (new.load_pressure_phase_rad - old.load_pressure_phase_rad)))
    return Amplitudes(**values, load_pressure_phase_rad=old.load_pressure_phase_rad + step * turn)


# ---- batched records (Amplitudes, Gains, ValveGains with array fields) -------------------------------

def take(record, index):
    """The entries `index` of a batched record (its fields arrays, nested records or None)."""
    return type(record)(**{k: v if v is None else take(v, index) if is_dataclass(v) else v[index]
                           for k, v in vars(record).items()})


def put(record, index, part):
    """A copy of a batched record with its entries `index` those of `part`."""
    def replaced(v, p):
        if v is None:
            return None
        if is_dataclass(v):
            return put(v, index, p)
        out = np.array(v)
        out[index] = p
        return out

    return type(record)(**{k: replaced(v, getattr(part, k)) for k, v in vars(record).items()})


def entry(record, k: int):
    """Entry k of a batched record, its fields Python numbers."""
    return type(record)(**{name: v if v is None else entry(v, k) if is_dataclass(v) else v[k].item()
                           for name, v in vars(record).items()})
