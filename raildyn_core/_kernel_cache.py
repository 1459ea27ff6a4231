"""numba's on-disk cache, keyed by the sources of all the compiled kernels together.

numba keys a cached function by the content of its own file only. The kernels call each other across
files (``integrate.rk4_run`` compiles ``models.nonlinear.rhs``, ``contact.normal_load`` and
``contact.polach`` into itself, and compiles in the status codes of ``status`` and the field layout of
``models.params.Params``), so an edit of
``polach.py`` alone left ``rk4_run`` loading its old machine code from the cache: old physics, silently.
Here the cache directory carries a hash of every kernel source: any edit of any of them starts a
fresh cache (one compilation, tens of seconds), and an unchanged tree loads as before.

The base directory is ``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside this package, else (not
writable) the user's cache directory. It is configured before numba is imported, through the
environment, so that worker processes started from this one agree.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any

#: Files holding @njit kernels or the constants they compile in, relative to the package.
KERNEL_SOURCES = (
    "integrate.py", "linear_response.py", "safety.py", "models/nonlinear.py", "models/suspension.py",
    "models/params.py", "contact/flange.py", "contact/geometry.py", "contact/polach.py",
    "contact/normal_load.py", "track/random.py", "track/hermite.py", "status.py", "iir.py", "spectra.py",
)
_BASE_ENV = "RAILDYN_NUMBA_CACHE_BASE"  # the directory before the hash was appended (for child processes)


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK)


def kernel_hash() -> str:
    root = Path(__file__).parent
    h = hashlib.sha256()
    for rel in KERNEL_SOURCES:
        p = root / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.exists() else b"")
    return h.hexdigest()[:16]


def configure() -> str:
    """Point numba's cache at a directory named after the kernel sources; returns it."""
    base = os.environ.get(_BASE_ENV) or os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        pkg_cache = Path(__file__).parent / "__pycache__"
        base = str(pkg_cache if _writable(pkg_cache) else Path.home() / ".cache" / "raildyn" / "numba")
    path = os.path.join(base, f"raildyn-kernels-{kernel_hash()}")
    os.environ[_BASE_ENV] = base
    os.environ["NUMBA_CACHE_DIR"] = path
    if "numba.core.config" in sys.modules:  # numba already imported: its config read the old value
        config: Any = sys.modules["numba.core.config"]
        config.CACHE_DIR = path
    return path
