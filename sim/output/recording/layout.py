"""The recording's note (a markdown page) and its blueprint (the layout a reviewer opens on)."""

from __future__ import annotations

from engine_gimbal.sim.output.recording.stream import TIMELINE, Recording


def markdown_note(sections: dict) -> str:
    """Markdown: each section a heading with a table of key/value pairs (dict) or free text."""
    lines = []
    for heading, body in sections.items():
        lines += [f"## {heading}", ""]
        if isinstance(body, dict):
            lines += ["| quantity | value |", "|---|---|"]
            lines += [f"| {k} | {_fmt(v)} |" for k, v in body.items()]
        else:
            lines.append(str(body))
        lines.append("")
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, dict):
        return "; ".join(f"{k} {_fmt(x)}" for k, x in v.items() if x is not None)
    return "-" if v is None else str(v)


def log_document(rec: Recording, markdown: str) -> None:
    with rec.part("run document"):
        rec.stream.log("run", rec.rr.TextDocument(markdown, media_type=rec.rr.MediaType.MARKDOWN), static=True)


def blueprint(signals: list[str], magnify: float | None, bode: list[str], scene: bool = True):
    """The layout a reviewer opens on: the engine (magnified and true), the signals, the Bode views (one
    pair of tabs per command amplitude, `bode` their path parts), the note."""
    import rerun.blueprint as rrb

    def series(name, prefixes):
        wanted = [s for s in signals if any(s.startswith(p) for p in prefixes)]
        return rrb.TimeSeriesView(origin="/", contents=[f"+ /{s}" for s in wanted], name=name) if wanted else None

    plots = [v for v in (series("rod and load: X_c, X_p, X_L1 (m)", ("command/", "actuator/x_p", "load/x_l1")),
                         series("gimbal angle (rad)", ("load/gimbal_angle",)),
                         series("pressures (Pa)", ("hydraulics/",)),
                         series("rod force (N)", ("actuator/rod_force",)),
                         series("valve: current (A), spool", ("valve/",)),
                         series("rod velocity (m/s)", ("actuator/rod_velocity",)),
                         series("controller terms (m of rod command)", ("control/error", "control/notch", "control/pid",
                                                                        "control/feedforward", "control/dpf",
                                                                        "control/output")),
                         series("integral gates (0 closed, 1 open)", ("control/gates",))) if v is not None]
    left = []
    if scene:
        views = []
        if magnify:
            views.append(rrb.Spatial3DView(origin="engine_magnified", name=f"engine, structural motion x{magnify:g}"))
        views.append(rrb.Spatial3DView(origin="engine", name="engine, true motion"))
        left.append(rrb.Tabs(*views, active_tab=0))
    if bode:
        tabs = []
        for key in bode:
            at = "" if len(bode) == 1 else f", {key}"
            tabs += [rrb.Vertical(rrb.Spatial2DView(origin=f"bode_log/{key}/amplitude",
                                                    name=f"Bode amplitude{at}, dB over log omega"),
                                  rrb.Spatial2DView(origin=f"bode_log/{key}/phase",
                                                    name=f"Bode phase{at}, deg over log omega"),
                                  name=f"Bode (log omega){at}"),
                     rrb.Vertical(rrb.TimeSeriesView(origin="/", contents=[f"+ /bode/{key}/*/amplitude_db/**"],
                                                     name=f"amplitude_db over omega{at} (timeline omega_mrad_s)"),
                                  rrb.TimeSeriesView(origin="/", contents=[f"+ /bode/{key}/*/phase_deg/**"],
                                                     name=f"phase_deg over omega{at} (timeline omega_mrad_s)"),
                                  name=f"Bode values{at}")]
        left.append(rrb.Tabs(*tabs, active_tab=0))
    left.append(rrb.TextDocumentView(origin="run", name="run"))
    right = [rrb.Grid(*plots, grid_columns=2)] if plots else []
    return rrb.Blueprint(rrb.Horizontal(rrb.Vertical(*left), *right), rrb.TimePanel(timeline=TIMELINE),
                         collapse_panels=False)
