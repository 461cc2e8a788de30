"""The import layering: data flows one way through sim/'s subpackages, and the leaf packages stay leaves.

Every import statement counts, at any depth (a function-level import hides an edge from a reader,
not from this test).  The allowed edges are the design, written once here and in sim/__init__.py's map:
the co-simulation does not import linear analysis, nothing below the command line imports it.
"""

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SHARED = "shared"  # sim/errors.py, io.py, paper.py, signals.py, config.py
# layer -> the layers it may import (besides itself)
ALLOWED = {
    SHARED: set(),
    "plant": {SHARED},
    "linear": {SHARED, "plant"},
    "timedomain": {SHARED, "plant"},
    "sizing": {SHARED, "plant"},
    "calibration": {SHARED, "plant", "linear"},
    "frequency": {SHARED, "plant", "linear", "timedomain", "sizing"},
    "ident": {SHARED, "frequency"},
    # model updating: the setup with free values, its balanced loop and its simulated sweeps
    "fit": {SHARED, "plant", "linear", "timedomain", "frequency"},
    "robust": {SHARED, "plant", "linear", "timedomain", "frequency"},
    # controller tuning: candidates on the balanced loop (linear), verified by robust's simulated route
    "tune": {SHARED, "plant", "linear", "timedomain", "frequency", "robust"},
    "output": {SHARED, "plant", "linear", "timedomain", "frequency", "ident", "sizing", "fit"},
    "cli": {SHARED, "plant", "linear", "calibration", "timedomain", "frequency", "ident", "output", "sizing", "fit",
            "robust", "tune"},
}
LEAVES = {"control": "control", "hydraulics": "hydraulics"}  # folder -> package; neither imports sim or the other


def _layer(module: str) -> str | None:
    """The sim layer of a dotted module name (engine_gimbal.sim.<layer>...), None outside sim."""
    parts = module.split(".")
    if parts[:2] != ["engine_gimbal", "sim"] or len(parts) < 3:
        return None
    return parts[2] if parts[2] in ALLOWED else SHARED


def _module_of(path: Path) -> str:
    rel = path.relative_to(REPO / "sim").with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(["engine_gimbal", "sim", *parts])


def _imports(path: Path, module: str) -> list[tuple[int, str]]:
    out = []
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.append((node.lineno, name))
            out += [(node.lineno, f"{name}.{a.name}") for a in node.names]  # `from pkg import module`
    return out


def _violations() -> list[str]:
    bad = []
    for path in sorted((REPO / "sim").rglob("*.py")):
        module = _module_of(path)
        own = _layer(module)
        if module == "engine_gimbal.sim":
            continue  # the package's docstring map
        for line, name in _imports(path, module):
            target = _layer(name)
            if target is not None and target != own and target not in ALLOWED[own]:
                bad.append(f"{path.relative_to(REPO)}:{line}: {own} imports {target} ({name})")
    for folder, package in LEAVES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            for line, name in _imports(path, f"engine_gimbal.{package}.x"):
                other = [p for p in ("engine_gimbal.sim", *(f"engine_gimbal.{q}" for q in LEAVES.values() if q != package))
                         if name == p or name.startswith(p + ".")]
                if other:
                    bad.append(f"{path.relative_to(REPO)}:{line}: {package} imports {name}")
    return bad


def test_no_layer_imports_one_it_may_not():
    assert _violations() == []


def test_every_sim_folder_is_a_known_layer():
    folders = {p.name for p in (REPO / "sim").iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders == set(ALLOWED) - {SHARED}


def test_the_check_sees_a_forbidden_edge(tmp_path, monkeypatch):
    """A co-simulation importing the linear loop is caught (the check can fail)."""
    probe = REPO / "sim" / "timedomain" / "cosim.py"
    text = probe.read_text()
    calls = []

    def fake_read(self, *a, **k):
        calls.append(self)
        return text + "\nfrom engine_gimbal.sim.linear.loop import linear_channels\n" if self == probe else orig(self)

    orig = Path.read_text
    monkeypatch.setattr(Path, "read_text", fake_read)
    assert any("timedomain imports linear" in v for v in _violations())
    assert probe in calls
