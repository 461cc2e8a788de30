"""Exports: the linear plant (.npz, .mat) evaluated independently by python-control against the
linearization, and the controller's coefficients (JSON, C header) run through direct-form filters
written here (and in C) against the controller itself."""

import importlib
import json
import re
import subprocess

import numpy as np
import pytest
import scipy.io
from cli_runner import run_gimbal as gimbal
from scipy.signal import bilinear

from engine_gimbal.control import build_controller
from engine_gimbal.control.export import controller_coefficients
from engine_gimbal.sim.linear.loop import discrete_response
from engine_gimbal.sim.plant.setup import load_setup

ct = importlib.import_module("control")  # python-control (a bare `import control` reads as our folder)

OMEGA = np.geomspace(1.0, 3000.0, 200)  # rad/s, below the 3141.6 rad/s Nyquist frequency
REL = 1e-9  # the acceptance


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """`gimbal export` of `paper` with a 1.5 ms delay (a whole cycle and a half: both delayed-demand
    paths of the sampled model), and the linearization it exported."""
    out = tmp_path_factory.mktemp("export") / "e"
    r = gimbal("export", "--set", "control.delay_s=0.0015", "--out", out)
    assert r.returncode == 0, r.stderr
    from engine_gimbal.sim.linear.linearize import plant_state_space

    setup = load_setup(None, None, None, ())
    return out, setup, plant_state_space(setup.plant, setup.hydraulics)


def _names(v) -> list[str]:
    """A name list as np.load (unicode array) or scipy.io.loadmat (cell array of char arrays) gives it."""
    return [str(np.ravel(x)[0]) if isinstance(x, np.ndarray) else str(x) for x in np.ravel(v)]


def _relative(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


@pytest.mark.parametrize("fmt", ["npz", "mat"])
def test_exported_continuous_model_reproduces_the_linearization(exported, fmt):
    """python-control's evaluation of the loaded A, B, C, D against C (j omega I - A)^-1 B of the
    linearization, every output, within 1e-9 relative."""
    out, _, ss = exported
    m = np.load(out / "plant.npz") if fmt == "npz" else scipy.io.loadmat(out / "plant.mat")
    sys_ = ct.ss(m["A"], m["B"], m["C"], m["D"])
    h = sys_(1j * OMEGA)  # (outputs, inputs, frequencies)
    n = ss.a.shape[0]
    ref = np.array([ss.c @ np.linalg.solve(1j * w * np.eye(n) - ss.a, ss.b[:, 0]) for w in OMEGA]).T
    assert h.shape[:2] == (3, 1) and _relative(h[:, 0, :], ref) < REL
    assert _names(m["OutputName"]) == ["x_p", "x_l1", "p_load"] and _names(m["OutputUnit"]) == ["m", "m", "Pa"]
    assert _names(m["InputName"]) == ["current"] and _names(m["InputUnit"]) == ["A"]
    assert _names(m["StateName"]) == list(ss.state_names) and len(_names(m["StateUnit"])) == n


def test_exported_sampled_model_reproduces_the_loop_plant(exported):
    """The sampled model (ZOH, 1.5 ms computation delay as delayed-demand states) evaluated by
    python-control at z = exp(j omega h) against linear.loop.discrete_response, within 1e-9."""
    out, setup, ss = exported
    m = np.load(out / "plant.npz")
    h = float(m["Ts"])
    assert float(m["delay_s"]) == 0.0015 and h == setup.config.simulation.control_period
    sys_d = ct.ss(m["Ad"], m["Bd"], m["Cd"], m["Dd"], h)
    got = sys_d(np.exp(1j * OMEGA * h))[:, 0, :]
    ref = discrete_response(ss, h, OMEGA, 0.0015)
    for i, name in enumerate(ss.output_names):
        assert _relative(got[i], ref[name]) < REL, name
    assert m["Ad"].shape[0] == ss.a.shape[0] + 2  # u_{k-1} and u_{k-2}


def test_exported_poles_are_those_gimbal_linearize_prints(exported):
    out, _, _ = exported
    r = gimbal("linearize", "--json")
    printed = sorted(p["omega_rad_s"] for p in json.loads(r.stdout)["composite_poles"])
    poles = np.linalg.eigvals(np.load(out / "plant.npz")["A"])
    from engine_gimbal.sim.linear.statespace import StateSpace, plant_modes

    m = np.load(out / "plant.npz")
    again = plant_modes(StateSpace(m["A"], m["B"], m["C"], m["D"], tuple(map(str, m["StateName"])),
                                   tuple(map(str, m["InputName"])), tuple(map(str, m["OutputName"]))))
    assert np.allclose([md.omega_rad_s for md in again.composite_poles], printed, rtol=REL, atol=0)
    assert poles.size == len(m["StateName"])


def _df1(rows, x, steady=False):
    """Direct form I cascade of biquads [b0, b1, b2, a1, a2]; steady: every section's past as if its
    first input had been applied forever (the controller's start="steady"), else from rest."""
    y = np.asarray(x, float)
    for b0, b1, b2, a1, a2 in rows:
        out = np.empty_like(y)
        dc = (b0 + b1 + b2) / (1.0 + a1 + a2) if steady else 0.0
        x1 = x2 = y[0] if steady else 0.0
        y1 = y2 = dc * y[0] if steady else 0.0
        for k, xk in enumerate(y):
            yk = b0 * xk + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
            x2, x1, y2, y1 = x1, xk, y1, yk
            out[k] = yk
        y = out
    return y


@pytest.mark.parametrize("preset", ["paper", "three-notch", "dpf", "uncompensated"])
def test_direct_form_of_the_exported_coefficients_reproduces_the_controller(preset, tmp_path):
    """Small random command and rod signals (|e| inside e_n and the taper's full band, supply at
    nominal: every gate open, the inner gain): v from the exported JSON through direct form I and the
    PID rules written here equals the controller's step() within 1e-12 of the signal (the forms round
    differently)."""
    setup = load_setup(None, None, preset, ())
    h = setup.config.simulation.control_period
    out = tmp_path / "e"
    assert gimbal("export", "--controller", preset, "--out", out).returncode == 0
    c = json.loads((out / "controller.json").read_text())
    ctrl = build_controller(setup.preset, 1, h)
    rng = np.random.default_rng(7)
    n = 600
    x_c = 1e-3 * np.cumsum(rng.normal(size=n)) * 0.02
    band = 0.9 * min(c["pid"]["e_n_m"], c["pid"]["gates"]["taper_a_m"] or np.inf) if c["kind"] == "combined" else 1e-4
    x_p = x_c - band * rng.uniform(-1, 1, n)
    p_l = 1e5 * rng.normal(size=n)
    ps = setup.hydraulics.supply_pressure
    v = np.array([ctrl.step(np.array([x_c[k]]), np.array([x_p[k]]), np.array([p_l[k]]), np.array([ps]))[0]
                  for k in range(n)])
    e = x_c - x_p
    if c["kind"] == "proportional":
        ref = c["proportional_factor"] * e
    else:
        pid = c["pid"]
        p_term = pid["f_k"] * pid["k_p"] * e  # inside e_n
        s = np.concatenate([[0.0], np.cumsum(e * c["dt_s"])[:-1]])  # forward Euler, gates open
        i_term = pid["k_i_per_s"] * s
        d_term = _df1(pid["derivative_sos"], e, steady=True) if pid["derivative_sos"] else 0.0
        ff = _df1(c["feedforward_sos"], x_c, steady=True) if c["feedforward_sos"] else 0.0
        assert c["notch_placement"] == "after_sum"
        ref = _df1(c["notch_sos"], p_term + i_term + d_term + ff)
        if c["dpf_sos"]:
            ref = ref - _df1(c["dpf_sos"], p_l, steady=True)
    assert np.max(np.abs(v - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("preset", ["paper", "three-notch"])
def test_notch_coefficients_match_scipy_bilinear_with_prewarping(preset):
    """Each exported notch biquad against scipy.signal.bilinear of Eq. 20's section at the prewarped
    sampling rate fs = c/2, c = omega_n / tan(omega_n h / 2): within 1e-9."""
    setup = load_setup(None, None, preset, ())
    h = setup.config.simulation.control_period
    rows = controller_coefficients(setup.preset, h)["notch_sos"]
    assert len(rows) == len(setup.preset.notch) >= 2
    for sec, row in zip(setup.preset.notch, rows):
        wn, wd = sec.omega_n, sec.omega_d
        c = wn / np.tan(wn * h / 2)
        b, a = bilinear([1 / wn**2, 2 * sec.zeta_n / wn, 1.0], [1 / wd**2, 2 * sec.zeta_d / wd, 1.0], fs=c / 2)
        b, a = b / a[0], a / a[0]
        assert np.allclose(row, [b[0], b[1], b[2], a[1], a[2]], rtol=1e-9, atol=1e-12)


def test_c_header_holds_the_json_numbers_and_compiles(tmp_path):
    """controller.h: every number equals the JSON's exactly (repr round trip), and a C direct form I of
    its notch cascade (compiled with gcc) gives the controller's notch impulse response within 1e-12."""
    out = tmp_path / "e"
    assert gimbal("export", "--out", out).returncode == 0
    c = json.loads((out / "controller.json").read_text())
    header = (out / "controller.h").read_text()
    rows = re.search(r"gimbal_notch_sos\[\d+\]\[5\] = \{(.*)\};", header).group(1)
    numbers = [float(x) for x in re.findall(r"-?\d+\.\d+(?:e-?\d+)?", rows)]
    assert numbers == [x for r in c["notch_sos"] for x in r]
    assert float(re.search(r"gimbal_pid_k_p = (.*);", header).group(1)) == c["pid"]["k_p"]
    prog = tmp_path / "notch.c"
    prog.write_text('#include <stdio.h>\n#include "controller.h"\nint main(void) {\n'
                    '  double x1[8] = {0}, x2[8] = {0}, y1[8] = {0}, y2[8] = {0};\n'
                    '  for (int k = 0; k < 200; ++k) {\n    double x = k == 0 ? 1.0 : 0.0;\n'
                    '    for (int s = 0; s < GIMBAL_NOTCH_SECTIONS; ++s) {\n'
                    '      const double *q = gimbal_notch_sos[s];\n'
                    '      double y = q[0] * x + q[1] * x1[s] + q[2] * x2[s] - q[3] * y1[s] - q[4] * y2[s];\n'
                    '      x2[s] = x1[s]; x1[s] = x; y2[s] = y1[s]; y1[s] = y; x = y;\n    }\n'
                    '    printf("%.17g\\n", x);\n  }\n  return 0;\n}\n')
    subprocess.run(["gcc", "-std=c99", "-O0", "-I", str(out), "-o", str(tmp_path / "notch"), str(prog)], check=True)
    got = np.array([float(x) for x in subprocess.run([str(tmp_path / "notch")], capture_output=True, text=True,
                                                      check=True).stdout.split()])
    setup = load_setup(None, None, "paper", ())
    net = build_controller(setup.preset, 1, setup.config.simulation.control_period).notch
    ref = np.array([net.step(np.array([1.0 if k == 0 else 0.0]))[0] for k in range(200)])
    assert np.max(np.abs(got - ref)) <= 1e-12
