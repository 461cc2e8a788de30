"""The compiled time loop: control cycles and physics steps of every lane, without the interpreter.

`advance` runs the lanes (the engines of one replicated MjModel) cycle after cycle, each lane on its
own instance (a row of P): per cycle the supply, the command and injection sources, the command
limiter, the controller (proportional, or notch network, nonlinear PID with the Eq. 23-25 gates,
feedforward and DPF from their SOS cascades), the computation delay's queue, and the recording of the
cycle's signals; then `substeps` physics steps of [rod force and seal friction, bearing friction,
mj_step, spool and pressures] with the coil current held (switching inside the step the delay puts it
in); then the watchdog.  It returns when a lane's instance has finished or failed, or an end stop was
reached (an event, for the driver to act on), or after `max_cycles`: all of its state lives in the
caller's arrays, so the next call goes on exactly where this one stopped.

The order of operations is cosim.CoSimulation's, and the arithmetic is the shared `@jitable`
equations' (see engine_gimbal.jitable): the two paths give the same bits.  Never compile with fastmath.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from engine_gimbal.control.command import limit_command, rod_command
from engine_gimbal.control.pid import error_taper, integral_update, proportional_term, stroke_gate, supply_gate
from engine_gimbal.control.sos import section_prime, section_step
from engine_gimbal.hydraulics.actuator import (
    displacement_and_leakage,
    euler_with_floor,
    pressure_force,
    pressure_rates_of,
    stribeck_friction,
)
from engine_gimbal.hydraulics.valve import (
    PORT_ITERATIONS,
    floating_port_pressure,
    port_flow,
    spool_command_of,
    spool_first_order,
    spool_second_order,
    valve_flows,
)
from engine_gimbal.sim.plant.mjcf import pitch_of
from engine_gimbal.sim.timedomain.cosim import (
    MAX_ANGLE_RAD,
    MAX_PRESSURE_OVER_SUPPLY,
    MAX_ROD_SPEED_M_S,
    MUJOCO_HUGE,
    implicit_friction,
)
from engine_gimbal.sim.timedomain.measures import END_STOP_FRACTION
from engine_gimbal.sim.timedomain.sources import CONSTANT, OFF, SINE, ramped_sine, sine
from engine_gimbal.sim.timedomain.supply import supply_change_at

from . import layout as L
from .jit import mj_kinematics, mj_step


@njit(cache=True, nogil=True)
def waveform(t, p, at):
    """A Waveform's value at t from its four P entries (shape, amplitude, omega, arm): sources.Waveform."""
    shape = p[at]
    if shape == OFF:
        return 0.0
    if shape == CONSTANT:
        value = p[at + 1]
    elif shape == SINE:
        value = p[at + 1] * sine(t, p[at + 2])
    else:
        value = p[at + 1] * ramped_sine(t, p[at + 2])
    return rod_command(value, p[at + 3]) if p[at + 3] > 0.0 else value


@njit(cache=True, nogil=True, inline="always")
def supply_at(t, p):
    """The instance's supply pressure at t (Pa): supply.ConstantSupply or supply.SupplyChange."""
    if p[L.SUP_KIND] == L.CONSTANT_SUPPLY:
        return p[L.SUP_START]
    return supply_change_at(t, p[L.SUP_START], p[L.SUP_END], p[L.SUP_T0], p[L.SUP_DUR])


@njit(cache=True, nogil=True)
def cascade(x, c, n, sos, state, li_row):
    """One SosFilter.step of cascade c (n sections of `sos`), state (sections, 2) in place; a steady-start
    cascade primes itself on its first sample (li_row[L.PRIMED + c])."""
    if li_row[L.PRIMED + c] == 0:
        y = x
        for k in range(n):
            y, state[k, 0], state[k, 1] = section_prime(y, sos[k, L.B0], sos[k, L.B2], sos[k, L.A2], sos[k, L.DC])
        li_row[L.PRIMED + c] = 1
    for k in range(n):
        x, state[k, 0], state[k, 1] = section_step(x, state[k, 0], state[k, 1], sos[k, L.B0], sos[k, L.B1], sos[k, L.B2],
                                                   sos[k, L.A1], sos[k, L.A2], sos[k, L.FIRST_ORDER] != 0.0)
    return x


@njit(cache=True, nogil=True)
def pid(e, p_s, x_p, p, h, nsos, sos, state, li_row, lf_row, sig):
    """control.NonlinearPid.step: P + I + D (m), its terms and gates into sig."""
    pt = proportional_term(e, p[L.E_N], p[L.KP_INNER], p[L.K_P])
    g1 = math.nan if math.isnan(p[L.SUP_LIM]) else supply_gate(p_s, p[L.SUP_LIM])
    g2 = math.nan if math.isnan(p[L.STR_LIM]) else stroke_gate(x_p, p[L.STR_LIM])
    g3 = math.nan if math.isnan(p[L.TAPER_END]) else error_taper(e, p[L.TAPER_A], p[L.TAPER_B], p[L.TAPER_END])
    it = 0.0
    if p[L.K_I] > 0.0:
        it = p[L.K_I] * lf_row[L.INTEGRAL]
        lf_row[L.INTEGRAL] = integral_update(lf_row[L.INTEGRAL], g1, g2, g3, e, h)
    d = 0.0
    if nsos[L.DERIVATIVE] > 0:
        d = cascade(e, L.DERIVATIVE, nsos[L.DERIVATIVE], sos[L.DERIVATIVE], state[L.DERIVATIVE], li_row)
    sig[L.C_P], sig[L.C_I], sig[L.C_D], sig[L.C_G1], sig[L.C_G2], sig[L.C_G3] = pt, it, d, g1, g2, g3
    return pt + it + d


@njit(cache=True, nogil=True)
def controller(x_c, x_p, p_load, p_s, p, h, nsos, sos, state, li_row, lf_row, sig):
    """control.ProportionalController / CombinedController.step: v (m), the signals into sig."""
    e = x_c - x_p
    sig[L.C_E] = e
    if p[L.CTL_KIND] != L.COMBINED:
        v = p[L.GAIN] * e
        sig[L.C_P], sig[L.C_I], sig[L.C_D], sig[L.C_FF], sig[L.C_NIN], sig[L.C_NOUT], sig[L.C_DPF] = v, 0.0, 0.0, 0.0, v, v, 0.0
        sig[L.C_G1], sig[L.C_G2], sig[L.C_G3], sig[L.C_V] = math.nan, math.nan, math.nan, v
        return v
    ff = 0.0
    if nsos[L.FEEDFORWARD] > 0:
        ff = cascade(x_c, L.FEEDFORWARD, nsos[L.FEEDFORWARD], sos[L.FEEDFORWARD], state[L.FEEDFORWARD], li_row)
    if p[L.PLACEMENT] == L.AFTER_SUM:
        notch_in = pid(e, p_s, x_p, p, h, nsos, sos, state, li_row, lf_row, sig) + ff
        notch_out = cascade(notch_in, L.NOTCH, nsos[L.NOTCH], sos[L.NOTCH], state[L.NOTCH], li_row)
        u = notch_out
    else:
        notch_in = e
        notch_out = cascade(e, L.NOTCH, nsos[L.NOTCH], sos[L.NOTCH], state[L.NOTCH], li_row)
        u = pid(notch_out, p_s, x_p, p, h, nsos, sos, state, li_row, lf_row, sig) + ff
    dpf = 0.0
    if nsos[L.DPF] > 0:
        dpf = cascade(p_load, L.DPF, nsos[L.DPF], sos[L.DPF], state[L.DPF], li_row)
    v = u - dpf
    sig[L.C_FF], sig[L.C_NIN], sig[L.C_NOUT], sig[L.C_DPF], sig[L.C_V] = ff, notch_in, notch_out, dpf, v
    return v


@njit(cache=True, nogil=True, inline="always")
def spool_step(spool, rate, command, p, at):
    """hydraulics.SpoolIntegrator.step with the six coefficients at p[at:]."""
    if p[L.SPOOL_ORDER] == 1.0:
        return spool_first_order(spool, command, p[at], p[at + 4]), rate
    return spool_second_order(spool, rate, command, p[at], p[at + 1], p[at + 2], p[at + 3], p[at + 4], p[at + 5])


@njit(cache=True, nogil=True, inline="always")
def hydraulic_step(lf_row, p, current, after, split, x, v, p_s, dt):
    """hydraulics.Stepper.advance on one lane's state (in place): exact spool update (split at the delay's
    switching instant), explicit-Euler pressures with the cavitation floor."""
    spool, rate, p_a, p_b = lf_row[L.SPOOL], lf_row[L.RATE], lf_row[L.PA], lf_row[L.PB]
    rated = p[L.RATED_CURRENT]
    if split:
        spool, rate = spool_step(spool, rate, spool_command_of(current, rated), p, L.SPA)
        spool, rate = spool_step(spool, rate, spool_command_of(after, rated), p, L.SPB)
    else:
        spool, rate = spool_step(spool, rate, spool_command_of(current, rated), p, L.SP)
    k_v, p_tr, g = p[L.K_V], p[L.P_TR], p[L.G]
    port = p_s
    if p[L.CHECK_VALVE] != 0.0 and port_flow(spool, p_a, p_b, p_s, k_v, p_tr, g) < 0.0:
        port = floating_port_pressure(spool, p_a, p_b, p_s, k_v, p_tr, g, PORT_ITERATIONS)
    q_a, q_b = valve_flows(spool, p_a, p_b, port, k_v, p_tr, g, p[L.P_T])
    d_a, d_b, l_a, l_b = displacement_and_leakage(p_a, p_b, v, p[L.AREA], p[L.C_INT], p[L.C_EXT])
    r_a, r_b = pressure_rates_of(q_a, q_b, d_a, d_b, l_a, l_b, x, p[L.BETA], p[L.AREA], p[L.DEAD], p[L.HALF_STROKE])
    lf_row[L.SPOOL], lf_row[L.RATE] = spool, rate
    lf_row[L.PA] = euler_with_floor(p_a, dt, r_a, p[L.FLOOR])
    lf_row[L.PB] = euler_with_floor(p_b, dt, r_b, p[L.FLOOR])


@njit(cache=True, nogil=True)
def cycle_start(j, t, lane, li, lf, ss, ring, P, SOS, NSOS, qpos, qvel, xmat, rec, row0, qrec, qrow0, srec, srow0,
                h, substeps):
    """Sample, control, queue the demand, record: the start of a control cycle on lane j."""
    i = li[j, L.INST]
    p, lf_row, li_row = P[i], lf[j], li[j]
    x_p = qpos[lane[j, L.ROD_Q]]
    p_s = supply_at(t, p)
    x_c = waveform(t, p, L.CMD)
    if p[L.LIM_ON] != 0.0:
        x_c = limit_command(x_c, lf_row[L.LIM_LAST], p[L.LIM_STROKE], p[L.LIM_STEP])
        lf_row[L.LIM_LAST] = x_c
    cyc = li_row[L.CYC]
    row = row0[i] + cyc
    sig = rec[row, L.R_CONTROL:]
    v = controller(x_c, x_p, lf_row[L.PA] - lf_row[L.PB], p_s, p, h, NSOS[i], SOS[i], ss[j], li_row, lf_row, sig)
    cc = v * p[L.CPM]
    demand = cc + waveform(t, p, L.INJ) if p[L.INJ_ON] != 0.0 else cc
    lag = int(p[L.LAG])
    size = lag + 2
    ring[j, cyc % size] = demand
    lf_row[L.AFTER] = ring[j, (cyc - lag) % size]
    lf_row[L.BEFORE] = ring[j, (cyc - lag - 1) % size]
    at_start = p[L.SWITCH_STEP] == 0.0 and p[L.SWITCH_TAU] == 0.0
    lf_row[L.CURRENT] = lf_row[L.AFTER] if at_start else lf_row[L.BEFORE]
    lf_row[L.CC], lf_row[L.DEMAND], lf_row[L.XC], lf_row[L.P_SUPPLY] = cc, demand, x_c, p_s
    vel = qvel[lane[j, L.ROD_V]]
    b = lane[j, L.BODY]
    pitch = pitch_of(xmat[b, 2], xmat[b, 8])
    out = rec[row]
    out[L.R_XC], out[L.R_XP], out[L.R_XL1], out[L.R_ANGLE] = x_c, x_p, p[L.ARM] * pitch, pitch
    out[L.R_CURRENT], out[L.R_CC], out[L.R_DEMAND] = lf_row[L.CURRENT], cc, demand
    out[L.R_SPOOL], out[L.R_PA], out[L.R_PB], out[L.R_PSUP] = lf_row[L.SPOOL], lf_row[L.PA], lf_row[L.PB], p_s
    f, _ = stribeck_friction(vel, p[L.COULOMB], p[L.BREAKAWAY], p[L.STRIBECK_V], p[L.COULOMB_V])
    out[L.R_FORCE] = pressure_force(lf_row[L.PA], lf_row[L.PB], vel, p[L.AREA], p[L.VISCOUS]) - f
    out[L.R_VEL] = vel
    if qrow0[i] >= 0:
        qrec[qrow0[i] + cyc, :] = qpos[lane[j, L.Q_LO]:lane[j, L.Q_HI]]
    if srow0[i] >= 0:
        srec[srow0[i] + cyc * substeps, L.S_CURRENT] = lf_row[L.CURRENT]


@njit(cache=True, nogil=True, inline="always")
def drive(j, lane, li, lf, P, qvel, ctrl, qfrc, damping):
    """Rod force and seal friction, bearing friction: what MuJoCo integrates over the next step."""
    p, lf_row = P[li[j, L.INST]], lf[j]
    rv = lane[j, L.ROD_V]
    vel = qvel[rv]
    f, slope = stribeck_friction(vel, p[L.COULOMB], p[L.BREAKAWAY], p[L.STRIBECK_V], p[L.COULOMB_V])
    force, c = implicit_friction(pressure_force(lf_row[L.PA], lf_row[L.PB], vel, p[L.AREA], p[L.VISCOUS]), f, slope, vel)
    ctrl[lane[j, L.ACT]] = force
    damping[rv] = p[L.ROD_DAMPING] + c
    if p[L.BEAR_ON] != 0.0:
        gv = lane[j, L.GIMBAL_V]
        omega = qvel[gv]
        torque, slope_g = stribeck_friction(omega, p[L.BEAR_TORQUE], p[L.BEAR_RATIO], p[L.BEAR_VS], p[L.BEAR_VC])
        qfrc[gv], cg = implicit_friction(p[L.GIMBAL_TORQUE], torque, slope_g, omega)
        damping[gv] = p[L.GIMBAL_DAMPING] + cg


@njit(cache=True, nogil=True, inline="always")
def after_step(j, s, t0, lane, li, lf, P, qpos, qvel, srec, srow0, dt, substeps):
    """The hydraulic step of lane j after physics step s of the cycle starting at t0."""
    i = li[j, L.INST]
    p, lf_row = P[i], lf[j]
    p_s = supply_at(t0 + (s + 1) * dt, p)
    js, tau = int(p[L.SWITCH_STEP]), p[L.SWITCH_TAU]
    current = lf_row[L.AFTER] if s > js or (s == js and tau == 0.0) else lf_row[L.BEFORE]
    x, v = qpos[lane[j, L.ROD_Q]], qvel[lane[j, L.ROD_V]]
    hydraulic_step(lf_row, p, current, lf_row[L.AFTER], s == js and tau > 0.0, x, v, p_s, dt)
    if srow0[i] >= 0:
        r = srec[srow0[i] + li[j, L.CYC] * substeps + s + 1]
        r[0], r[1], r[2], r[3], r[4], r[5], r[6] = lf_row[L.SPOOL], lf_row[L.PA], lf_row[L.PB], x, v, p_s, lf_row[L.CURRENT]


@njit(cache=True, nogil=True)
def watch(j, lane, li, lf, P, qpos, qvel, ctrl, xmat):
    """cosim.CoSimulation._watch for lane j at the end of a cycle: the fatal reason (0: none), in its
    override order; and the rod on its end stop (an L.END_STOP event, once)."""
    i = li[j, L.INST]
    p, lf_row = P[i], lf[j]
    b = lane[j, L.BODY]
    why = 0
    if abs(pitch_of(xmat[b, 2], xmat[b, 8])) > MAX_ANGLE_RAD:
        why = L.ANGLE
    p_max = MAX_PRESSURE_OVER_SUPPLY * max(p[L.SUPPLY_NOMINAL], lf_row[L.P_SUPPLY])
    if lf_row[L.PA] > p_max or lf_row[L.PB] > p_max:
        why = L.PRESSURE
    if abs(qvel[lane[j, L.ROD_V]]) > MAX_ROD_SPEED_M_S:
        why = L.VELOCITY
    finite = np.isfinite(lf_row[L.PA]) and np.isfinite(lf_row[L.PB]) and np.isfinite(lf_row[L.SPOOL])
    for a in range(lane[j, L.Q_LO], lane[j, L.Q_HI]):
        finite = finite and np.isfinite(qpos[a])
    for a in range(lane[j, L.V_LO], lane[j, L.V_HI]):
        finite = finite and np.isfinite(qvel[a])
    if not finite:
        why = L.NON_FINITE
    if not abs(ctrl[lane[j, L.ACT]]) < MUJOCO_HUGE:
        why = L.CONTROL
    if why:
        li[j, L.EVENT] |= L.FATAL
        li[j, L.REASON] = why
    elif p[L.END_STOP_EXPECTED] == 0.0 and li[j, L.ON_STOP] == 0:
        if abs(qpos[lane[j, L.ROD_Q]]) >= END_STOP_FRACTION * p[L.PLANT_HALF_STROKE]:
            li[j, L.ON_STOP] = 1
            li[j, L.EVENT] |= L.END_STOP


@njit(cache=True, nogil=True)
def end_of_cycle(lane, li, lf, P, cycles, qpos, qvel, ctrl, xmat, warn_number, warn_info, warn_seen, warn_kinds,
                 warn_width):
    """Count the cycle, watch every lane and MuJoCo's warning counters, flag finished instances; True if
    any lane has an event for the driver."""
    nl = lane.shape[0]
    for j in range(nl):
        if li[j, L.INST] >= 0:
            li[j, L.CYC] += 1
            watch(j, lane, li, lf, P, qpos, qvel, ctrl, xmat)
    for k in range(warn_kinds.shape[0]):  # MuJoCo's own instability warnings, attributed by their index
        w = warn_kinds[k]
        if warn_number[w] > warn_seen[k]:
            warn_seen[k] = warn_number[w]
            j = min(warn_info[w] // warn_width[k], nl - 1)
            if li[j, L.INST] >= 0:
                li[j, L.EVENT] |= L.FATAL
                li[j, L.REASON] = L.MUJOCO + k
                li[j, L.INFO] = warn_info[w]
    event = False
    for j in range(nl):
        if li[j, L.INST] >= 0:
            if li[j, L.CYC] == cycles[li[j, L.INST]]:
                li[j, L.EVENT] |= L.FINISHED
            event = event or li[j, L.EVENT] != 0
    return event


@njit(cache=True, nogil=True)
def advance(m_ptr, d_ptr, qpos, qvel, ctrl, xmat, qfrc, damping, warn_number, warn_info, warn_seen, warn_kinds,
            warn_width, lane, li, lf, ss, ring, P, SOS, NSOS, cycles, rec, row0, qrec, qrow0, srec, srow0,
            substeps, h, dt, rate, max_cycles):
    """Run the lanes for up to max_cycles control cycles (see the module docstring); returns the cycles
    run.  An instance ends (FINISHED) when its cycles are done; lanes with li[j, INST] < 0 are idle.
    rate: 1/h when a whole number of Hz (times are cycle / rate, as cosim.step_times), else 0."""
    nl = lane.shape[0]
    mj_kinematics(m_ptr, d_ptr)
    for done in range(max_cycles):
        for j in range(nl):
            if li[j, L.INST] >= 0:
                c = li[j, L.CYC]
                cycle_start(j, c / rate if rate > 0 else c * h, lane, li, lf, ss, ring, P, SOS, NSOS, qpos, qvel,
                            xmat, rec, row0, qrec, qrow0, srec, srow0, h, substeps)
        for s in range(substeps):
            for j in range(nl):
                if li[j, L.INST] >= 0:
                    drive(j, lane, li, lf, P, qvel, ctrl, qfrc, damping)
            mj_step(m_ptr, d_ptr)
            for j in range(nl):
                if li[j, L.INST] >= 0:
                    c = li[j, L.CYC]
                    after_step(j, s, c / rate if rate > 0 else c * h, lane, li, lf, P, qpos, qvel, srec, srow0, dt,
                               substeps)
        mj_kinematics(m_ptr, d_ptr)
        if end_of_cycle(lane, li, lf, P, cycles, qpos, qvel, ctrl, xmat, warn_number, warn_info, warn_seen,
                        warn_kinds, warn_width):
            return done + 1
    return max_cycles
