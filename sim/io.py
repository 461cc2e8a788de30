"""Small output helpers: atomic writes (text and matplotlib figures) and JSON."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def replace_atomic(path: str | Path, write: Callable[[str], None], suffix: str = ".tmp") -> Path:
    """Create `path` through write(temporary_name) in the same folder and a rename, so that the file is
    either complete or absent; it gets the permissions of a plainly created file (not mkstemp's 0600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_atomic(path: str | Path, text: str) -> Path:
    """Write text to path atomically (see replace_atomic)."""
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(text)

    return replace_atomic(path, write)


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG atomically (see replace_atomic)."""
    return replace_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi), suffix=".png")


def dumps(obj) -> str:
    return json.dumps(obj, indent=2, sort_keys=False) + "\n"
