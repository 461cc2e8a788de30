"""A tuning run as text: the summary it prints and its report (markdown), both from its record
(tune.json's dict) alone: compute first, then format."""

from __future__ import annotations


def _f(x, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def _short(name: str, preset: str) -> str:
    return name.removeprefix(f"control.presets.{preset}.")


def parameter_rows(doc: dict) -> list[tuple[str, ...]]:
    preset = doc["inputs"]["preset"]
    rows = [("parameter", "unit", "start", "tuned", "bounds", "scale")]
    for p in doc["parameters"]:
        rows.append((_short(p["name"], preset), p["unit"], _f(p["start"], 6), _f(p["tuned"], 6),
                     f"{p['lower']:.4g} .. {p['upper']:.4g}", p["scale"]))
    return rows


def result_rows(doc: dict) -> list[tuple[str, ...]]:
    """Per specification and design: the linearized score (with tolerances also the worst plant's) and the
    simulated one on the nominal plant, pass, and the simulated pass rate over the plants (with tolerances)."""
    rows = [("specification", "design", "linearized score", "simulated score", "simulated", "pass rate")]
    if doc["inputs"]["tolerances"] is not None:
        rows[0] = ("specification", "design", "linearized score (nominal / worst)", "simulated score (nominal)",
                   "simulated (nominal)", "simulated pass rate")
    for spec in doc["inputs"]["specs"]:
        n = spec["name"]
        for label in ("start", "tuned"):
            lin = doc["linearized"][label]["plants"]
            sim = doc["verification"][label]
            plants = sim["plants"]
            rate = f"{100 * sim['pass_rate'][n]:.0f} % of {len(plants)}" if len(plants) > 1 else "-"
            score = _f(lin[0]["scores"][n]) if lin else "-"
            if len(lin) > 1:  # the nominal and the worst plant
                score += " / " + _f(min((p["scores"][n] for p in lin if p["scores"][n] is not None), default=None))
            rows.append((n, label, score, _f(plants[0]["scores"][n]), "pass" if plants[0]["passed"][n] else "FAIL",
                         rate))
    return rows


def margin_rows(doc: dict) -> list[tuple[str, ...]]:
    rows = [("margins (nominal)", "design", "gain dB", "phase deg", "delay s", "modulus", "pole radius")]
    for label in ("start", "tuned"):
        lin = doc["linearized"][label]["plants"]
        if lin:
            for what, m in (("small-signal", lin[0]["small_signal_margins"]),
                            ("amplitude-aware", lin[0]["amplitude_margins"])):
                rows.append((what, label, _f(m["gain_margin_db"]), _f(m["phase_margin_deg"]),
                             _f(m["delay_margin_s"]), _f(m["modulus_margin"]), f"{lin[0]['pole_radius']:.6f}"))
        m = doc["verification"][label]["plants"][0]["margins"]
        if m:
            rows.append(("simulated sweep", label, _f(m["gain_margin_db"]), _f(m["phase_margin_deg"]),
                         _f(m["delay_margin_s"]), _f(m["modulus_margin"]), "-"))
    return rows


def _grid(rows) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "".join("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() + "\n" for r in rows)


def summary_text(doc: dict) -> str:
    s = doc["search"]
    plants = 1 if doc["inputs"]["tolerances"] is None else doc["inputs"]["tolerances"]["samples"] + 1
    if plants == 1:
        stages = f"{s['evaluations_de']} differential evolution in {s['generations']} generations, " \
                 f"{s['evaluations_polish']} polish"
    else:
        stages = (f"{s['evaluations_de']} differential evolution on the nominal plant in {s['generations']} "
                  f"generations; {s['evaluations_robust']} + {s['evaluations_polish']} polish on all {plants} plants")
    head = (f"tuned {doc['inputs']['preset']} -> {doc['name']}: {s['evaluations']} evaluations ({stages}), "
            f"search {s['wall_time_s']:.0f} s, run {doc['wall_time_s']:.0f} s\n")
    feasible = doc["linearized"]["tuned"]["feasible"]
    return (head + ("" if feasible else "  NO FEASIBLE DESIGN FOUND: the tuned design breaks a minimum margin\n")
            + _grid(parameter_rows(doc)) + _grid(result_rows(doc)) + _grid(margin_rows(doc)))


def report_markdown(doc: dict, figure: str) -> str:
    def table(rows):
        out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
        out += ["| " + " | ".join(r) + " |" for r in rows[1:]]
        return "\n".join(out)

    s, i = doc["search"], doc["inputs"]
    return "\n\n".join([
        f"# gimbal tune: {i['preset']} -> {doc['name']}",
        f"Specifications: {', '.join(x['name'] for x in i['specs'])}; amplitude {i['amplitude_deg']:g} deg; "
        f"plants: {'nominal' if i['tolerances'] is None else str(i['tolerances']['samples']) + ' samples of ' + i['tolerances']['path'] + ' and the nominal'} "
        f"({i['aggregate']}). Search: {s['method']}, seed {s['seed']}, {s['evaluations']} evaluations, "
        f"{s['wall_time_s']:.0f} s.",
        f"![before and after]({figure})",
        "## Parameters", table(parameter_rows(doc)),
        "## Specifications (linearized objective; simulated verification)", table(result_rows(doc)),
        "## Margins", table(margin_rows(doc)),
        "Load the tuned preset with `--config tuned.toml` (it is the configuration's preset there); "
        f"`--controller {i['preset']}` still gives the start.\n"])
