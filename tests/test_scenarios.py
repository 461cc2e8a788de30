"""`gimbal simulate`: every scenario runs from the command line and writes documented columns.

Each scenario runs once per module (in-process, tests/cli_runner.py), its columns shared by the checks."""

import csv

import numpy as np
import pytest
from cli_runner import assert_bad_input, run_gimbal

from engine_gimbal.sim.signals import signal
from engine_gimbal.sim.timedomain.scenarios import SCENARIOS
from engine_gimbal.sim.timedomain.tables import columns


def _run(out, scenario, engine, *extra):
    r = run_gimbal("simulate", "--scenario", scenario, "--duration-s", "1.0", "--out", out, "--engine", engine, *extra)
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} == {"timeseries.csv", "timeseries.png", "run.json"}
    with (out / "timeseries.csv").open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == columns()  # documented columns, units in their names
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(rows[0])}


@pytest.fixture(scope="module")
def scenario_columns(tmp_path_factory, engine):
    """scenario_columns(name): the CSV columns of `gimbal simulate --scenario name --duration-s 1.0`,
    run once per module."""
    cache = {}

    def get(scenario):
        if scenario not in cache:
            cache[scenario] = _run(tmp_path_factory.mktemp("simulate") / scenario, scenario, engine)
        return cache[scenario]

    return get


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_scenario_runs_and_writes_its_columns(scenario_columns, scenario):
    d = scenario_columns(scenario)
    assert len(d["time_s"]) == 1000 and np.all(np.isfinite(d["x_p_m"]))


def test_columns_come_from_the_signal_catalogue():
    assert signal("x_p").csv_column == "x_p_m" and signal("p_a").csv_column == "p_a_pa"
    assert {signal(name).csv_column for name in ("x_c", "x_p", "p_supply", "control/gate_supply")} <= set(columns())
    with pytest.raises(KeyError, match="signal: expected one of .*x_p.*, got 'x_q'"):
        signal("x_q")


def test_startup_shows_the_supply_gate(scenario_columns):
    """Eq. 23: the integral is gated off while the supply is at or below 0.9 of nominal, on above it."""
    d = scenario_columns("startup")
    low = d["p_supply_pa"] <= 0.9 * 24e6
    assert low[0] and not low[-1]
    assert np.all(d["gate_supply"][low] == 0) and np.all(d["gate_supply"][~low] == 1)
    assert np.all(d["i_term_m"][low] == 0)  # held at its start value (zero) while gated


def test_pressure_loss_freezes_the_integral(scenario_columns):
    d = scenario_columns("pressure-loss")
    lost = d["p_supply_pa"] <= 0.9 * 24e6
    assert lost[-1] and not lost[0]
    assert np.all(d["gate_supply"][lost] == 0)
    i_after = d["i_term_m"][lost]
    assert np.all(i_after == i_after[0])  # held, not reset, while the supply is low


def test_stroke_end_command_is_clipped(scenario_columns):
    d = scenario_columns("stroke-end")
    assert np.max(d["x_c_m"]) == pytest.approx(0.1176, rel=1e-9)  # [command] stroke_limit_m (8 deg through R)


@pytest.mark.parametrize("args, what", [
    (("--scenario", "nope"), "invalid choice"),
    (("--scenario", "step", "--duration-s", "-1"), "duration"),
    (("--scenario", "step", "--duration-s", "1e9"), "duration <= 600 s"),
    (("--scenario", "sine", "--frequency-rad-s", "1e9"), "Nyquist"),
])
def test_simulate_bad_input(tmp_path, args, what):
    assert_bad_input(run_gimbal("simulate", *args, cwd=tmp_path), what)
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("scenario, breaks", [("step", "engine_gimbal.sim.output.folder.save_figure"),
                                              ("step", "engine_gimbal.sim.output.folder.timeseries_csv_text")])
def test_interrupted_output_leaves_no_folder(tmp_path, monkeypatch, capsys, scenario, breaks):
    """Ctrl-C while the run folder is being written: exit 130 and no folder, not a half-written one."""
    import importlib

    from engine_gimbal.sim.cli import main

    module, name = breaks.rsplit(".", 1)

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(importlib.import_module(module), name, interrupt)
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", scenario, "--duration-s", "0.05", "--out", str(out)]) == 130
    assert list(tmp_path.iterdir()) == []  # neither run nor its .partial stage
    assert "interrupted" in capsys.readouterr().err
