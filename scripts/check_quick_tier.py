"""Check the quick test tier: it calls every public function, and line coverage stays above the floors.

Runs `pytest -m "not slow"` under coverage.py (line coverage, branch off) and then

  * lists every public function and method of the package -- module-level `def`s and the methods of
    module-level classes whose names do not start with `_`, in sim/, control/, hydraulics/ and
    engine_gimbal/ -- whose body ran no line; any that is not in SLOW_ONLY (below, with the reason it
    runs only in the full suite) fails the check;
  * prints line coverage per package (sim, control, hydraulics) and fails below QUICK_FLOORS.

With --full it also runs the whole suite under coverage, checks that it calls every SLOW_ONLY function,
and checks FULL_FLOORS.  Exit code 0 when
everything holds, 1 when a check fails (or the tests do), 2 on bad usage.

Usage: python scripts/check_quick_tier.py [--full] [--keep DIR]

Functions whose body is one line on the `def` line itself, and bodies with no executable statement
(a docstring or `...` only: protocol methods), cannot be told apart from their definition by line
coverage; they are listed as unchecked rather than guessed.  So are numba-compiled functions (`@njit`,
`@jit`: machine code, invisible to coverage.py), whose lines are also left out of the percentages.
"""

from __future__ import annotations

import argparse
import ast
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# source folder -> import name (pyproject.toml's [tool.setuptools.package-dir])
SOURCES = {"sim": "engine_gimbal.sim", "control": "engine_gimbal.control", "hydraulics": "engine_gimbal.hydraulics",
           "engine_gimbal": "engine_gimbal"}
PACKAGES = ("sim", "control", "hydraulics")  # the ones with a coverage floor

# "module:function" or "module:Class.method" -> why only the full suite calls it.
SLOW_ONLY: dict[str, str] = {
    **{f"engine_gimbal.sim.executor:{name}": "a dask.distributed cluster: tests/test_robust_runs.py"
       for name in ("Dask.__init__", "Dask.close", "Dask.map", "Dask.stream", "cluster_executor")},
}

# Line coverage floors, percent, a little below the measured values (README: "Tests").  Measured on
# 2026-12-15: quick tier sim 94.8, control 97.5, hydraulics 97.9; full suite sim 94.9, control 97.5,
# hydraulics 97.9.
QUICK_FLOORS = {"sim": 94.0, "control": 97.0, "hydraulics": 97.0}
FULL_FLOORS = {"sim": 94.5, "control": 97.0, "hydraulics": 97.0}


COMPILERS = ("njit", "jit")  # decorators whose functions run as machine code: coverage.py cannot trace them


@dataclass(frozen=True)
class Function:
    name: str  # module:qualname
    path: Path
    def_line: int
    body_lines: range  # the lines of the body after the docstring (may include nested definitions)
    compiled: bool = False  # numba-compiled (tests/test_kernel.py checks it against the reference loop)


def _compiled(node) -> bool:
    for d in node.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in COMPILERS:
            return True
    return False


def module_name(path: Path) -> str:
    rel = path.relative_to(REPO)
    parts = list(rel.with_suffix("").parts)
    parts[0] = SOURCES[parts[0]]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> range:
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]  # the docstring is not executed
    if not body:
        return range(0)
    return range(body[0].lineno, node.end_lineno + 1)


def public_functions(path: Path) -> list[Function]:
    """Module-level public functions and the public methods of module-level public classes."""
    tree = ast.parse(path.read_text(), str(path))
    mod, out = module_name(path), []
    defs = (ast.FunctionDef, ast.AsyncFunctionDef)
    for node in tree.body:
        if isinstance(node, defs) and not node.name.startswith("_"):
            out.append(Function(f"{mod}:{node.name}", path, node.lineno, _body_lines(node), _compiled(node)))
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if isinstance(item, defs) and not item.name.startswith("_"):
                    out.append(Function(f"{mod}:{node.name}.{item.name}", path, item.lineno, _body_lines(item)))
    return out


def source_files() -> list[Path]:
    return sorted(p for folder in SOURCES for p in (REPO / folder).rglob("*.py"))


def run_under_coverage(data_file: Path, marker: str | None) -> int:
    """Run pytest (the quick tier if marker is "not slow", else all) under coverage; pytest's exit code."""
    rc = data_file.with_suffix(".rc")
    rc.write_text("[run]\nbranch = False\nsource =\n" + "".join(f"    {REPO / f}\n" for f in SOURCES)
                  + f"data_file = {data_file}\n")
    cmd = [sys.executable, "-m", "coverage", "run", f"--rcfile={rc}", "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    cmd += ["-m", marker] if marker else []
    print(f"$ {' '.join(cmd[2:])}", flush=True)
    return subprocess.run(cmd, cwd=REPO, check=False).returncode


@dataclass(frozen=True)
class Lines:
    """Per source file: its statement lines and the ones the run executed."""

    statements: dict[Path, set[int]]
    executed: dict[Path, set[int]]

    def percent(self, package: str) -> float:
        files = [p for p in self.statements if p.relative_to(REPO).parts[0] == package]
        n = sum(len(self.statements[p]) for p in files)
        return 100.0 * sum(len(self.executed[p]) for p in files) / n if n else 100.0


def compiled_lines(path: Path) -> set[int]:
    """The lines of every numba-compiled function of a file (private ones too): left out of the measure."""
    out: set[int] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _compiled(node):
            out |= set(range(node.lineno, node.end_lineno + 1))
    return out


def measured_lines(data_file: Path) -> Lines:
    """Statement and executed lines per file, the compiled functions' lines left out."""
    import coverage

    cov = coverage.Coverage(data_file=str(data_file), config_file=False)
    cov.load()
    statements, executed = {}, {}
    for path in source_files():
        _, lines, _, missing, _ = cov.analysis2(str(path))
        kept = set(lines) - compiled_lines(path)
        statements[path], executed[path] = kept, kept - set(missing)
    return Lines(statements, executed)


def check_floors(label: str, lines: Lines, floors: dict[str, float]) -> bool:
    ok = True
    print(f"\nline coverage, {label}:")
    for pkg in PACKAGES:
        got = lines.percent(pkg)
        ok &= got >= floors[pkg]
        print(f"  {pkg:<11} {got:5.1f} %   floor {floors[pkg]:4.1f} %{'   BELOW THE FLOOR' if got < floors[pkg] else ''}")
    return ok


def uncalled_functions(lines: Lines) -> tuple[list[Function], list[Function], list[Function]]:
    """(every public function, those the run did not call, those line coverage cannot judge)."""
    functions, uncalled, unchecked = [], [], []
    for path in source_files():
        for f in public_functions(path):
            functions.append(f)
            body = [n for n in f.body_lines if n in lines.statements[path]]
            if f.compiled or not body or body[0] == f.def_line:
                unchecked.append(f)
            elif not any(n in lines.executed[path] for n in body):
                uncalled.append(f)
    return functions, uncalled, unchecked


def check_public_functions(lines: Lines) -> bool:
    functions, uncalled, unchecked = uncalled_functions(lines)
    stale = sorted(set(SLOW_ONLY) - {f.name for f in functions})
    called_anyway = sorted((set(SLOW_ONLY) - set(stale)) - {f.name for f in uncalled})
    missing = [f for f in uncalled if f.name not in SLOW_ONLY]
    print(f"\npublic functions and methods: {len(functions)}; called by the quick tier: "
          f"{len(functions) - len(uncalled) - len(unchecked)}; slow-only: {len(uncalled) - len(missing)}; "
          f"unchecked: {len(unchecked)}")
    for f in unchecked:
        why = ("numba-compiled: coverage.py cannot trace it (tests/test_kernel.py checks the kernel against the "
               "reference loop)") if f.compiled else "no statement apart from its def line, e.g. a protocol stub"
        print(f"  unchecked ({why}): {f.name}")
    for f in uncalled:
        if f.name in SLOW_ONLY:
            print(f"  slow-only: {f.name} -- {SLOW_ONLY[f.name]}")
    for f in missing:
        print(f"  NOT CALLED by the quick tier: {f.name}  ({f.path.relative_to(REPO)}:{f.def_line})")
    for name in stale:
        print(f"  SLOW_ONLY names no public function: {name}")
    for name in called_anyway:
        print(f"  SLOW_ONLY lists {name}, which the quick tier calls: remove it")
    return not (missing or stale or called_anyway)


def check_slow_only_called(lines: Lines) -> bool:
    """The full suite calls every SLOW_ONLY function."""
    never = sorted(set(SLOW_ONLY) & {f.name for f in uncalled_functions(lines)[1]})
    for name in never:
        print(f"  SLOW_ONLY lists {name}, which not even the full suite calls")
    return not never


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--full", action="store_true", help="also run the whole suite under coverage (default: quick tier only)")
    p.add_argument("--keep", type=Path, default=None, metavar="DIR",
                   help="keep the coverage data files in DIR (default: a temporary folder, removed)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        quick_data = folder / "quick.coverage"
        if run_under_coverage(quick_data, "not slow") != 0:
            print("the quick tier failed: fix the tests first", file=sys.stderr)
            return 1
        quick = measured_lines(quick_data)
        ok = check_public_functions(quick)
        ok &= check_floors("quick tier (pytest -m 'not slow')", quick, QUICK_FLOORS)
        if args.full:
            full_data = folder / "full.coverage"
            if run_under_coverage(full_data, None) != 0:
                print("the full suite failed: fix the tests first", file=sys.stderr)
                return 1
            full = measured_lines(full_data)
            ok &= check_slow_only_called(full)
            ok &= check_floors("full suite", full, FULL_FLOORS)
    print("\nok" if ok else "\nFAILED", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
