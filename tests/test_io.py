"""Atomic writes: complete or absent, and with the permissions of a plainly created file."""

import os

import pytest

from sim.io import replace_atomic, write_atomic


def test_written_file_has_plain_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        path = write_atomic(tmp_path / "a.csv", "x\n")
    finally:
        os.umask(mask)
    assert path.read_text() == "x\n"
    assert path.stat().st_mode & 0o777 == 0o644  # 0666 less the umask, not mkstemp's 0600


def test_failed_write_leaves_nothing(tmp_path):
    (tmp_path / "b.csv").write_text("old\n")

    def fail(tmp):
        with open(tmp, "w") as f:
            f.write("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replace_atomic(tmp_path / "b.csv", fail)
    assert [p.name for p in tmp_path.iterdir()] == ["b.csv"] and (tmp_path / "b.csv").read_text() == "old\n"
