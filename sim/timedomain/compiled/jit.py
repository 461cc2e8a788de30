"""What has to happen before the kernel is compiled or loaded: numba's cache folder, the shared
equations handed to numba, and libmujoco's entry points.

* Cache.  numba checks a cached function only against its own source file, not against the functions
  it compiled in from elsewhere, so an edited equation would load the old machine code.  The folder is
  therefore chosen here, keyed by a hash of every source the kernel compiles (this package's modules and
  the modules of every `engine_gimbal.jitable` function) and of the numba, llvmlite, mujoco, numpy and
  Python versions: `$GIMBAL_CACHE_DIR`, else `$XDG_CACHE_HOME/engine-gimbal` (default `~/.cache/...`),
  never site-packages (which may be read-only); a temporary folder if that cannot be written.
* Equations.  Every `@jitable` function is registered with numba (register_jitable), and the shared
  helpers get their scalar meaning: the C library's exp/tanh/sin/cos/atan2 (numba calls them too), a
  conditional for `where`, min/max for `clip`.
* MuJoCo.  libmujoco is loaded into the JIT's symbol table and mj_step / mj_kinematics are declared as
  external functions of two pointers (MjModel._address, MjData._address): a call by symbol name, so the
  cached machine code binds it again in every process (a ctypes pointer would not be cacheable).
"""

from __future__ import annotations

import glob
import hashlib
import inspect
import math
import os
import sys
import tempfile
from pathlib import Path

import llvmlite
import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from numba import types
from numba.extending import overload, register_jitable

import engine_gimbal.control  # noqa: F401  (the modules whose @jitable functions the kernel calls)
import engine_gimbal.hydraulics  # noqa: F401
import engine_gimbal.sim.plant.mjcf  # noqa: F401
import engine_gimbal.sim.timedomain.cosim  # noqa: F401
import engine_gimbal.sim.timedomain.sources  # noqa: F401
import engine_gimbal.sim.timedomain.supply  # noqa: F401
from engine_gimbal import jitable

PACKAGE = Path(__file__).resolve().parent
CACHE_ENV = "GIMBAL_CACHE_DIR"


def kernel_sources() -> list[Path]:
    """Every source file whose text the compiled kernel depends on."""
    own = sorted(PACKAGE.glob("*.py"))
    shared = {Path(inspect.getsourcefile(f)).resolve() for f in jitable.REGISTRY} | {Path(jitable.__file__).resolve()}
    return own + sorted(shared - set(own))


def source_key() -> str:
    """Hash of the kernel's sources and of the library versions its machine code depends on."""
    h = hashlib.sha256()
    for path in kernel_sources():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    versions = (numba.__version__, llvmlite.__version__, mujoco.__version__, np.__version__, sys.version)
    h.update(repr(versions).encode())
    return h.hexdigest()[:20]


def cache_root() -> Path:
    """The user cache folder of the project's compiled code."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "engine-gimbal"


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_folder() -> Path:
    """Where this version of the kernel is cached (created if need be)."""
    folder = cache_root() / f"numba-{source_key()}"
    if _writable(folder):
        return folder
    fallback = Path(tempfile.gettempdir()) / f"engine-gimbal-{os.getuid() if hasattr(os, 'getuid') else 'user'}" / folder.name
    fallback.mkdir(parents=True, exist_ok=True)
    return fallback


CACHE_FOLDER = cache_folder()
numba.config.CACHE_DIR = str(CACHE_FOLDER)  # before any @njit(cache=True) below is created

for _fn in jitable.REGISTRY:
    register_jitable(_fn)


@overload(jitable.exp)
def _exp(x):
    return lambda x: math.exp(x)


@overload(jitable.tanh)
def _tanh(x):
    return lambda x: math.tanh(x)


@overload(jitable.sin)
def _sin(x):
    return lambda x: math.sin(x)


@overload(jitable.cos)
def _cos(x):
    return lambda x: math.cos(x)


@overload(jitable.atan2)
def _atan2(y, x):
    return lambda y, x: math.atan2(y, x)


@overload(jitable.where)
def _where(condition, a, b):
    return lambda condition, a, b: a if condition else b


@overload(jitable.clip)
def _clip(x, lo, hi):
    return lambda x, lo, hi: min(max(x, lo), hi)


def _library() -> str:
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found[0]
    raise RuntimeError(f"compiled engine: expected libmujoco in {folder}, found none (use --engine reference)")


LIBMUJOCO = _library()
llvm.load_library_permanently(LIBMUJOCO)
_TWO_POINTERS = types.void(types.intp, types.intp)
mj_step = types.ExternalFunction("mj_step", _TWO_POINTERS)
mj_kinematics = types.ExternalFunction("mj_kinematics", _TWO_POINTERS)
