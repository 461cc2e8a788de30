"""What a tuning run writes: the tuned preset as a configuration overlay with its provenance, and the
run's record (tune.json).

The overlay holds the tuned controller as a complete new preset (`[control.presets.<name>]`, the start
preset's table with the tuned values) selected as the configuration's preset, and the values the start
run had above the defaults and the model file (its --config and --set), so that `--config FILE` alone
reproduces the tuned run, and `--controller <start>` still gives the start preset unchanged.
"""

from __future__ import annotations

import copy
import hashlib
import math
from pathlib import Path

from engine_gimbal.sim.config import load_config
from engine_gimbal.sim.overlay import Overlay
from engine_gimbal.sim.plant.setup import Setup
from engine_gimbal.sim.tune.objective import Assessment, Problem
from engine_gimbal.sim.tune.search import SearchResult
from engine_gimbal.sim.tune.verify import Verification


def tuned_table(problem: Problem, values, description: str) -> dict:
    """The tuned preset's whole table: the start's with the added structure and the tuned values."""
    config = load_config(problem.config, problem.sets + problem.space.settings_of(values))
    table = copy.deepcopy(dict(config.control["presets"][problem.preset]))
    table["description"] = description
    return table


def overlay_text(problem: Problem, start: Setup, name: str, values, header: list[str]) -> str:
    """The overlay (see the module docstring): `header` as comments, the carried values, the new preset."""
    out = Overlay(list(header))
    out.put("control.preset", name, [f"the tuned preset (from {problem.preset!r}; `--controller {problem.preset}` "
                                     f"gives the start)"])
    skip = (f"control.presets.{problem.preset}.", f"control.presets.{name}.", "control.preset")
    for key, layer in start.parameters.overridden().items():
        if not key.startswith(skip):
            out.put(key, start.parameters.values[key], [f"from {layer}, as in the start run"])
    free = {f.name: f for f in problem.space.free}
    notes = [f"tuned: {f.name.removeprefix(f'control.presets.{problem.preset}.')} = {v:.6g} {f.unit} (start "
             f"{f.start:.6g}, bounds {f.lower:.6g} .. {f.upper:.6g}, {f.bounds_from})" for f, v in zip(free.values(), values)]
    notes += [f"added: {s.name.removeprefix(f'control.presets.{problem.preset}.')} (started at {s.value:g})"
              for s in problem.space.added]
    out.table(f"control.presets.{name}", tuned_table(problem, values, f"tuned from {problem.preset} by gimbal tune"),
              notes)
    return out.text()


def file_hash(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _number(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def assessment_dict(problem: Problem, a: Assessment) -> dict:
    """A candidate's linearized figures (per plant; the nominal first when it is a sample)."""
    return {"objective": _number(a.objective), "feasible": a.feasible, "error": a.error,
            "plants": [{"objective": _number(p.objective), "violation": p.violation,
                        "scores": {s.name: _number(v) for s, v in zip(problem.specs, p.scores)},
                        "passed": {s.name: ok for s, ok in zip(problem.specs, p.passed)},
                        "amplitude_margins": {k: _number(v) for k, v in p.amplitude_margins.items()},
                        "small_signal_margins": {k: _number(v) for k, v in p.small_signal_margins.items()},
                        "pole_radius": p.pole_radius} for p in a.plants]}


def verification_dict(v: Verification) -> dict:
    out = {}
    for label, runs in v.designs.items():
        out[label] = {"pass_rate": {s.name: v.pass_rate(label, i) for i, s in enumerate(v.specs)},
                      "plants": [{"scores": {s.name: _number(x) for s, x in zip(v.specs, r.scores)},
                                  "passed": {s.name: ok for s, ok in zip(v.specs, r.passed)},
                                  "margins": {k: _number(x) for k, x in r.margins.items()}, "error": r.error}
                                 for r in runs]}
    return out


def search_dict(result: SearchResult, settings) -> dict:
    stages = result.history.stages
    return {"method": "differential evolution (scipy, best1bin, Latin hypercube start, deferred updating) + compass search",
            "seed": settings.seed, "popsize": settings.popsize, "generations_limit": settings.generations,
            "generations": result.generations, "tol": settings.tol, "polish_budget": settings.polish_evaluations,
            "evaluations": result.evaluations, "evaluations_de": stages.count("de"),
            "evaluations_polish": stages.count("polish"), "evaluations_robust": stages.count("robust"),
            "global_phase_plants": "nominal" if stages.count("robust") else "all",
            "wall_time_s": result.wall_time_s, "best_stage": stages[result.index]}


def space_dict(problem: Problem, tuned) -> list[dict]:
    return [{"name": f.name, "unit": f.unit, "lower": f.lower, "upper": f.upper, "start": f.start,
             "tuned": float(v), "scale": "log" if f.log else "linear", "bounds_from": f.bounds_from}
            for f, v in zip(problem.space.free, tuned)]
