"""Offline Rerun recordings (.rrd) of a run: the 3-D scene, the signals, the Bode data and a note.

Entity paths mirror the block diagram (SI values; the unit is in each series' name; the catalogue
sim.signals gives each signal's path):

    command/x_c                    rod position command, m
    control/...                    error, notch in/out, P/I/D, feedforward, DPF terms (m of rod
                                   command), integral gates (0 closed .. 1 open), controller output
    valve/current, valve/spool     coil current (A), spool opening (-1..1)
    hydraulics/p_a, p_b, p_supply  chamber and supply pressures, Pa
    actuator/x_p, rod_velocity, rod_force      m, m/s, N
    load/x_l1, load/gimbal_angle   R times the measured body's pitch (m), that pitch (rad)
    engine/<body>/<geom>           the MJCF's bodies and visual geoms, true motion
    engine_magnified/...           the same with the compliant mounts' deflection magnified
    bode/<amplitude>/<channel>/amplitude_db/<source>, .../phase_deg/<source>   on the sequence timeline
                                   `omega_mrad_s` (omega in milli-rad/s), the exact sweep values; one
                                   <amplitude> per command amplitude ("0.5deg", or "scheduled")
    bode_log/<amplitude>/amplitude, .../phase   the same drawn over log10(omega) (a log axis)
    run                            markdown: the run's report, parameters, how to read it

Time series live on the `sim_time` timeline (s).  Styling is logged once as static and a
blueprint is saved with the recording.  The file is written to a temporary name and renamed when
complete.  A logging failure warns (the run and its other outputs go on) unless strict.

Modules: `stream` (the atomic, soft-failing recording), `series`, `scene`, `bode`, `layout`.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from engine_gimbal.sim.output.recording.bode import log_bode
from engine_gimbal.sim.output.recording.layout import blueprint, log_document
from engine_gimbal.sim.output.recording.scene import DEFAULT_MAGNIFY, log_scene, magnified_qpos
from engine_gimbal.sim.output.recording.series import log_signals
from engine_gimbal.sim.output.recording.stream import Recording, strict_default, warn


def write_recording(path, *, series=None, model: mujoco.MjModel | None = None, magnify: float | None = DEFAULT_MAGNIFY,
                    bode_rows=None, markdown: str = "", strict: bool | None = None) -> Path | None:
    """Write one recording: the signals and scene of `series` (a TimeSeries with qpos in `model`'s
    order, one instance), the Bode rows, and the note.  Returns the path, or None when writing failed
    (a warning says why)."""
    try:
        rec = Recording(path, strict=strict)
    except Exception as exc:  # rerun missing or the file cannot be opened
        if strict or (strict is None and strict_default()):
            raise
        warn(f"could not start a recording at {path} ({type(exc).__name__}: {exc}); none written")
        return None
    try:
        signals = log_signals(rec, series) if series is not None else []
        scene = series is not None and model is not None and series.qpos is not None
        if scene:
            log_scene(rec, model, series.time, series.qpos, "engine")
            if magnify:
                log_scene(rec, model, series.time, magnified_qpos(model, series.qpos, magnify), "engine_magnified")
        curves = log_bode(rec, bode_rows)[1] if bode_rows else []
        log_document(rec, markdown)
        bp = None
        with rec.part("blueprint"):
            bp = blueprint(signals, magnify if scene else None, curves, scene)
    except BaseException:
        rec.discard()
        raise
    return rec.close(bp)  # discards the file itself if interrupted
