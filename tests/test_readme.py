"""The README's set-up commands are the ones CI runs."""

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    blocks = readme.split("```")[1::2]
    commands = [b.strip() for b in blocks if "pip install" in b]
    assert len(commands) == 2, "exactly two set-up commands"
    test_cmd = next(c for c in commands if "pytest" in c)
    assert test_cmd in (REPO / ".ci" / "run").read_text()
