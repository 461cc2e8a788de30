"""Frequency-response tables (sim/frequency/response.py, tables.py): round trip, format detection, selection, every input error.

All tables here are synthetic, made up for the tests (or evaluated from the paper's Table 4 model).
"""

import os

import numpy as np
import pytest
from oracle import structural

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.tables import (
    SWEEP_COLUMNS,
    TABLE2_TOLERANCES,
    Tolerances,
    read_frf,
    read_frf_table,
    read_tolerances,
    select_frf,
    sweep_csv_text,
    write_sweep_csv,
)


def table4_structural(omega):
    """Synthetic: X_L1/X_p from the paper's Table 4."""
    return structural(omega, 6)


def write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


SWEEP = """omega_rad_s,channel,source,amplitude_db,phase_deg
10,structural,simulated,0.1,-1.0
20,structural,simulated,0.4,-3.0
10,x_p,simulated,-0.2,-20.0
20,x_p,simulated,-0.9,-45.0
10,x_p,linearized,-0.21,-20.5
20,x_p,linearized,-0.95,-45.5
"""  # synthetic


# ---- round trip and writing ----------------------------------------------------------------------

def test_round_trip_is_exact_and_phases_are_unwrapped(tmp_path):
    w = np.arange(40.0, 300.0, 0.5)
    h = table4_structural(w) * np.exp(-1j * w * 0.02)  # synthetic; a delay makes the phase wrap often
    wrapped = np.degrees(np.angle(h))
    structural = FrequencyResponse(w, 20 * np.log10(np.abs(h)), wrapped, "structural", "simulated", 0.5)
    xp = FrequencyResponse(w[::7], -0.01 * w[::7], -0.3 * w[::7], "x_p", "linearized", 0.5)
    path = tmp_path / "out" / "sweep.csv"
    write_sweep_csv(path, [structural, xp])
    assert os.listdir(path.parent) == ["sweep.csv"]  # atomic: no temporary file left behind
    assert path.read_text().splitlines()[0] == ",".join(SWEEP_COLUMNS)
    back = read_frf(path, channel="structural")
    np.testing.assert_array_equal(back.omega_rad_s, w)
    np.testing.assert_array_equal(back.amplitude_db, structural.amplitude_db)
    assert np.max(np.abs(np.diff(back.phase_deg))) < 180.0  # unwrapped along the grid
    assert np.min(back.phase_deg) < -360.0  # really unwrapped, not left in (-180, 180]
    np.testing.assert_allclose(np.exp(1j * np.radians(back.phase_deg)), np.exp(1j * np.radians(wrapped)), atol=1e-12)
    assert back.phase_deg[0] == wrapped[0]  # unwrapping starts at the lowest frequency
    assert (back.channel, back.source) == ("structural", "simulated")
    back = read_frf(path, channel="x_p")
    np.testing.assert_array_equal(back.phase_deg, xp.phase_deg)
    assert [(r.channel, r.source) for r in read_frf_table(path)] == [("structural", "simulated"),
                                                                     ("x_p", "linearized")]


def test_complex_and_from_complex():
    w = np.array([50.0, 60.0, 70.0])
    h = table4_structural(w)
    r = FrequencyResponse.from_complex(w, h, "structural", "linearized")
    np.testing.assert_allclose(r.complex(), h, rtol=1e-12)
    with pytest.raises(InputError, match="has no phase_deg"):
        FrequencyResponse(w, r.amplitude_db).complex()


def test_write_errors(tmp_path):
    w = np.array([1.0, 2.0])
    ok = FrequencyResponse(w, w, w, "structural", "simulated")
    with pytest.raises(InputError, match="no phase_deg; the sweep format needs phase"):
        write_sweep_csv(tmp_path / "a.csv", [FrequencyResponse(w, w, None, "structural", "simulated")])
    with pytest.raises(InputError, match="appears twice"):
        write_sweep_csv(tmp_path / "a.csv", [ok, ok])
    with pytest.raises(InputError, match="channel must be a non-empty name without commas.*got 'a,b'"):
        write_sweep_csv(tmp_path / "a.csv", [FrequencyResponse(w, w, w, "a,b", "simulated")])
    with pytest.raises(InputError, match="source must be one of simulated, linearized, small_signal, measured, got 'guessed'"):
        sweep_csv_text([FrequencyResponse(w, w, w, "structural", "guessed")])
    with pytest.raises(InputError, match="channel must be"):
        sweep_csv_text([FrequencyResponse(w, w, w, None, "simulated")])
    assert not (tmp_path / "a.csv").exists()


def test_record_validation():
    with pytest.raises(InputError, match="must increase strictly, got 1 after 2"):
        FrequencyResponse([1.0, 2.0, 1.0], [0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="one length"):
        FrequencyResponse([1.0, 2.0], [0.0, 0.0, 0.0])


# ---- reading -------------------------------------------------------------------------------------

def test_plain_format_with_and_without_phase_comments_and_blank_lines(tmp_path):
    p = write(tmp_path, "# synthetic test data\nomega_rad_s, amplitude_db\n\n60,-1.5\n70,2.0\n# end\n")
    r = read_frf(p, channel="ignored for plain files")
    np.testing.assert_array_equal(r.omega_rad_s, [60.0, 70.0])
    assert r.phase_deg is None and r.channel is None and r.source is None
    p = write(tmp_path, "omega_rad_s,amplitude_db,phase_deg\n60,-1.5,-10\n70,2.0,-200\n")
    np.testing.assert_array_equal(read_frf(p).phase_deg, [-10.0, -200.0])
    p = write(tmp_path, "amplitude_db,omega_rad_s\n-1.5,60\n2.0,70\n")  # any column order
    np.testing.assert_array_equal(read_frf(p).amplitude_db, [-1.5, 2.0])
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbfomega_rad_s,amplitude_db\r\n60,-1.5\r\n70,2.0\r\n")  # spreadsheet export
    np.testing.assert_array_equal(read_frf(p).omega_rad_s, [60.0, 70.0])


def test_selection_by_channel_and_source(tmp_path):
    p = write(tmp_path, SWEEP)
    r = read_frf(p, channel="structural")  # its only source
    np.testing.assert_array_equal(r.amplitude_db, [0.1, 0.4])
    r = read_frf(p, channel="x_p", source="linearized")
    np.testing.assert_array_equal(r.phase_deg, [-20.5, -45.5])
    with pytest.raises(InputError, match=r"holds several channels \(structural, x_p\); select one with --channel"):
        read_frf(p)
    with pytest.raises(InputError, match="has no channel 'x_l1'; channels present: structural, x_p"):
        read_frf(p, channel="x_l1")
    with pytest.raises(InputError, match=r"channel 'x_p' holds several sources \(simulated, linearized\)"):
        read_frf(p, channel="x_p")
    with pytest.raises(InputError, match="has no source 'linearized'; sources present: simulated"):
        read_frf(p, channel="structural", source="linearized")
    assert select_frf(read_frf_table(p), "x_p", "simulated").amplitude_db[1] == -0.9


@pytest.mark.parametrize("text, match", [
    ("omega_rad_s,channel,source,amplitude_db\n1,a,simulated,0\n2,a,simulated,0\n",
     "expected columns omega_rad_s,channel,source,amplitude_db,phase_deg, got omega_rad_s,channel,source,"
     r"amplitude_db \(missing phase_deg\)"),
    ("omega_rad_s,phase_deg\n1,0\n2,0\n",
     r"expected columns omega_rad_s,amplitude_db\[,phase_deg\], got omega_rad_s,phase_deg \(missing amplitude_db\)"),
    ("omega_rad_s,amplitude_db,coherence\n1,0,1\n2,0,1\n", r"\(unexpected coherence\)"),
    ("frequency_hz,gain\n1,0\n2,0\n", "header frequency_hz,gain matches neither the sweep format"),
    ("omega_rad_s,amplitude_db\n1,0\n2,abc\n", r"line 3, column amplitude_db: expected a number, got 'abc'"),
    ("omega_rad_s,amplitude_db\n1,0\n2,\n", r"line 3, column amplitude_db: expected a number, got ''"),
    ("omega_rad_s,amplitude_db,phase_deg\n1,0,0\n2,0,nan\n",
     r"line 3, column phase_deg: expected a finite number, got 'nan'"),
    ("omega_rad_s,amplitude_db\n1,0\n2,0,5\n", r"line 3: expected 2 fields \(omega_rad_s,amplitude_db\), got 3"),
    ("omega_rad_s,amplitude_db\n2,0\n1,0\n", r"line 3: omega_rad_s must increase strictly, got 1 after 2"),
    ("omega_rad_s,amplitude_db\n0,0\n1,0\n", r"line 2: omega_rad_s must be > 0, got 0"),
    (SWEEP.replace("20,x_p,linearized", "5,x_p,linearized"),
     "line 7: omega_rad_s must increase strictly within channel 'x_p' / source 'linearized', got 5 after 10"),
    ("omega_rad_s,amplitude_db\n1,0\n", "1 frequency, at least 2 expected"),
    (SWEEP + "30,x_l1,simulated,0,0\n", "1 frequency within channel 'x_l1' / source 'simulated', at least 2"),
    ("omega_rad_s,amplitude_db\n", "no data rows after the header"),
    ("# only a comment\n", "is empty; expected a header line"),
    (SWEEP.replace("10,x_p,simulated", "10,x_p,guessed"),
     "line 4, column source: expected one of simulated, linearized, small_signal, measured, got 'guessed'"),
    ("omega_rad_s,amplitude_db,amplitude_db\n1,0,0\n2,0,0\n", "column amplitude_db appears more than once"),
])
def test_read_errors(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_frf(write(tmp_path, text), channel="x_p", source="linearized")


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="frequency-response file not found: .*nothing.csv"):
        read_frf(tmp_path / "nothing.csv")
    with pytest.raises(InputError, match="tolerance file not found"):
        read_tolerances(tmp_path / "nothing.csv")


# ---- tolerances ----------------------------------------------------------------------------------

def test_table2_tolerances():
    # Paper Table 2, amplitude only.
    want = {60: 1, 70: 2, 75: 2, 80: 3, 90: 3, 100: 2, 110: 3, 130: 5, 140: 8, 150: 8, 160: 8}
    assert dict(zip(TABLE2_TOLERANCES.omega_rad_s, TABLE2_TOLERANCES.amplitude_tol_db)) == want
    assert TABLE2_TOLERANCES.phase_tol_deg is None
    amp, phase = TABLE2_TOLERANCES.at([70.0, 160.0])
    np.testing.assert_array_equal(amp, [2.0, 8.0])
    assert phase is None
    with pytest.raises(InputError, match=r"paper Table 2\) lists no tolerance at 65, 170 rad/s; it covers 60, 70"):
        TABLE2_TOLERANCES.at([60.0, 65.0, 170.0])
    with pytest.raises(ValueError):
        TABLE2_TOLERANCES.amplitude_tol_db[0] = 5.0  # the constant is read-only


def test_read_tolerances(tmp_path):
    t = read_tolerances(write(tmp_path, "omega_rad_s,amplitude_tol_db,phase_tol_deg\n60,1,5\n70,2,10\n"))
    assert isinstance(t, Tolerances)
    amp, phase = t.at([70.0])
    assert (amp[0], phase[0]) == (2.0, 10.0)
    assert read_tolerances(write(tmp_path, "omega_rad_s,amplitude_tol_db\n60,1\n")).phase_tol_deg is None


@pytest.mark.parametrize("text, match", [
    ("omega_rad_s,amplitude_db\n60,1\n",
     r"expected columns omega_rad_s,amplitude_tol_db\[,phase_tol_deg\], got omega_rad_s,amplitude_db "
     r"\(missing amplitude_tol_db; unexpected amplitude_db\)"),
    ("omega_rad_s,amplitude_tol_db\n60,0\n", "line 2, column amplitude_tol_db: expected a tolerance > 0, got 0"),
    ("omega_rad_s,amplitude_tol_db\n60,x\n", "line 2, column amplitude_tol_db: expected a number, got 'x'"),
    ("omega_rad_s,amplitude_tol_db\n70,1\n60,1\n", "line 3: omega_rad_s must increase strictly, got 60 after 70"),
    ("omega_rad_s,amplitude_tol_db\n", "at least 1 frequency expected"),
])
def test_tolerance_errors(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_tolerances(write(tmp_path, text))
