"""Benchmark: the project's sweep against a plain scipy solve_ivp simulation of the same plant (issue 17).

The peer is what a user would write with scipy alone, on the `uncompensated` preset (proportional
control, no notch, no feedforward), one engine at a time:
  * 11 states: the linear mechanics of MuJoCo at rest from the project's own linearization
    (sim.linear.linearize.mechanics_qacc_route about plant.statics' equilibrium: 4 joint deflections
    and their velocities; X_L1 from output_rows), plus the spool and the two chamber pressures of the
    nonlinear hydraulic ODE (hydraulics.actuator.derivatives, the same values) driven by the full rod
    force (pressure force, viscous and seal friction: hydraulics.actuator.piston_force);
  * the 1 kHz controller in Python: X_c from the sweep's own command waveform through the command
    limiter, v = K_p (X_c - X_p), the current v K_o A_p / K_qi, held over the cycle;
  * one scipy.integrate.solve_ivp call (RK23, rtol 1e-2, scipy's default atol) per 1 ms control
    interval, from the state the last one ended in; samples at the start of each cycle, as the
    co-simulation records them;
  * each frequency over exactly the co-simulation's cycles, fitted by the same sine fit over the same
    window (sim.frequency.sweep.fit_window, measures.sine_fit).
Prints: the peer's wall time and cost per simulated second; the largest gain (dB) and phase (deg)
differences of X_p/X_c and X_L1/X_c between peer and project (the peer's mechanics are linear, the
project's are MuJoCo's own nonlinear ones, so they differ a little); the project's sweep (same
frequencies, same work: each frequency its own window, no injection twins, resolve excluded on both
sides as the peer reuses it) on 1 worker and on all the machine's cores, and its speed-up over the peer.
Usage: python scripts/bench_peer.py [--quick] (--quick: 60 and 160 rad/s, seconds, for CI).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from engine_gimbal.control import CommandLimiter
from engine_gimbal.hydraulics import HydraulicInputs, HydraulicState, holding_state
from engine_gimbal.hydraulics.actuator import derivatives, piston_force
from engine_gimbal.sim.executor import machine_workers
from engine_gimbal.sim.frequency.sweep import (
    DEFAULT_FREQUENCIES,
    SweepJob,
    fit_window,
    resolve,
    run_sweep,
    sweep_instances,
)
from engine_gimbal.sim.linear.linearize import mechanics_qacc_route, output_rows
from engine_gimbal.sim.plant.setup import equilibrium
from engine_gimbal.sim.timedomain.cosim import step_times
from engine_gimbal.sim.timedomain.measures import sine_fit

PRESET = "uncompensated"
QUICK_FREQUENCIES = (60.0, 160.0)  # rad/s: --quick
RTOL = 1e-2  # the peer's relative tolerance (RK23), as a user would leave it for a Bode plot


class Peer:
    """The 11-state plant of one engine for solve_ivp: y = [dq (4), qvel (4), spool, p_a, p_b]."""

    def __init__(self, setup):
        plant, hyd = setup.plant, setup.hydraulics
        if hyd.spool_order != 1:
            raise SystemExit(f"bench_peer: expected the first-order spool of the default config, got order "
                             f"{hyd.spool_order}")
        model, idx = plant.model, plant.engines[0]
        rest = equilibrium(plant)
        ctrl = np.zeros(model.nu)
        ctrl[idx.actuator] = rest.rod_force
        self.a_m, b_m = mechanics_qacc_route(model, ctrl, qpos=rest.qpos)
        self.b_f = b_m[:, idx.actuator]
        self.c = output_rows(plant, qpos=rest.qpos)  # X_p, X_L1 (m) per unit [dq, qvel]
        self.nv, self.rod, self.load, self.hyd = model.nv, idx.rod_dof, rest.rod_force, hyd
        self.x_p0 = float(rest.qpos[idx.rod_qpos])
        self.p_s = float(hyd.supply_pressure)
        hold, _ = holding_state(hyd, rest.rod_force)
        self.y0 = np.concatenate([np.zeros(2 * model.nv), [hold.spool[0], hold.p_a[0], hold.p_b[0]]])
        self.current_per_metre = setup.current_per_metre

    def rhs(self, t, y, current):
        """dy/dt at y for a held coil current (A), on Python floats (the project's equations accept them)."""
        nv, rod, hyd = self.nv, self.rod, self.hyd
        spool, p_a, p_b = float(y[2 * nv]), float(y[2 * nv + 1]), float(y[2 * nv + 2])
        x_p, v = self.x_p0 + float(y[rod]), float(y[nv + rod])
        force = piston_force(p_a, p_b, v, hyd)
        d = derivatives(HydraulicState(spool, 0.0, p_a, p_b), HydraulicInputs(current, x_p, v, self.p_s), hyd)
        out = np.empty(2 * nv + 3)
        out[:2 * nv] = self.a_m @ y[:2 * nv] + self.b_f * (force - self.load)
        out[2 * nv:] = (d.spool, d.p_a, d.p_b)
        return out

    def run(self, command, cycles: int, h: float, limiter: CommandLimiter, gain: float) -> dict:
        """Samples at the start of each cycle: time, x_c, x_p, x_l1 (m)."""
        nv, y = self.nv, self.y0.copy()
        times = step_times(0, cycles, h)
        out = {k: np.empty(cycles) for k in ("x_c", "x_p", "x_l1")}
        limiter.reset()
        self.calls, self.evaluations = 0, 0
        for k, t in enumerate(times):
            x_p = self.x_p0 + y[self.rod]
            x_c = limiter.step(command(t))
            current = float(gain * (x_c[0] - x_p) * self.current_per_metre)
            out["x_c"][k], out["x_p"][k], out["x_l1"][k] = x_c[0], x_p, self.c[1] @ y[:2 * nv]
            sol = solve_ivp(self.rhs, (t, t + h), y, method="RK23", rtol=RTOL, args=(current,))
            if not sol.success:
                raise SystemExit(f"bench_peer: solve_ivp failed at t = {t:.3f} s: {sol.message}")
            y = sol.y[:, -1]
            self.calls, self.evaluations = self.calls + 1, self.evaluations + sol.nfev
        out["time"] = times
        return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help=f"reduced settings for CI: {QUICK_FREQUENCIES} rad/s")
    args = p.parse_args(argv)
    freqs = QUICK_FREQUENCIES if args.quick else DEFAULT_FREQUENCIES
    one, five, _ = os.getloadavg()
    print(f"before: load average {one:.2f} / {five:.2f} (1 / 5 min), {machine_workers()} cores")
    ctx = resolve(SweepJob(None, None, PRESET, freqs, direct=False))
    setup, h = ctx.setup, ctx.control_period
    spec = setup.preset
    if spec.kind != "proportional":
        raise SystemExit(f"bench_peer: expected a proportional preset, got {spec.name!r} ({spec.kind})")
    gain = float(spec.proportional_factor)
    limits = setup.config.command
    peer = Peer(setup)
    instances = sweep_instances(ctx)
    run_sweep(ctx, workers=1)  # the kernel loaded (its start-up is bench_sweep.py's business)

    t0 = time.perf_counter()
    got = {"x_p": [], "x_l1": []}
    calls = evaluations = 0
    for w, inst in zip(ctx.frequencies, instances):
        s = peer.run(inst.command, inst.cycles, h, CommandLimiter(limits.stroke_limit, limits.rate_limit, h), gain)
        calls, evaluations = calls + peer.calls, evaluations + peer.evaluations
        sel = fit_window(ctx, _Times(s["time"]), float(w))
        x_c = sine_fit(s["time"][sel], s["x_c"][sel], w)
        for ch in got:
            got[ch].append(sine_fit(s["time"][sel], s[ch][sel], w) / x_c)
    peer_wall = time.perf_counter() - t0
    simulated = sum(i.cycles for i in instances) * h

    t0 = time.perf_counter()
    ours_1 = run_sweep(ctx, workers=1)
    wall_1 = time.perf_counter() - t0
    cores = machine_workers()
    t0 = time.perf_counter()
    ours_all = run_sweep(ctx, workers=cores)
    wall_all = time.perf_counter() - t0

    kind = "default" if freqs == DEFAULT_FREQUENCIES else "reduced"
    print(f"{kind} {PRESET} sweep: {len(freqs)} frequencies, {simulated:.1f} s simulated, "
          f"{ours_1.instance_steps} instance-steps")
    print(f"scipy peer (solve_ivp RK23 rtol {RTOL:g}, one call per {1e3 * h:g} ms, 11 states, 1 process): "
          f"{peer_wall:.2f} s, {peer_wall / simulated:.3f} s per simulated second, {evaluations / calls:.1f} "
          f"right-hand sides per call")
    for ch in got:
        ratio = np.array(got[ch]) / ours_1.responses[ch]
        print(f"peer vs project, {ch}/x_c: max |gain difference| {np.max(np.abs(20 * np.log10(np.abs(ratio)))):.3f} dB, "
              f"max |phase difference| {np.max(np.abs(np.degrees(np.angle(ratio)))):.2f} deg")
    assert all(np.array_equal(ours_1.responses[c], ours_all.responses[c]) for c in ours_1.responses)
    print(f"project (compiled engine): {wall_1:.2f} s on 1 worker, {wall_all:.2f} s on {cores} workers; speed-up over "
          f"the peer {peer_wall / wall_1:.1f}x on 1 worker (goal >= 15), {peer_wall / wall_all:.1f}x on {cores} "
          f"(goal >= 25)")
    one, five, _ = os.getloadavg()
    print(f"after: load average {one:.2f} / {five:.2f} (1 / 5 min)")


class _Times:
    """The `time` a fit window is cut from."""

    def __init__(self, time):
        self.time = time


if __name__ == "__main__":
    main()
