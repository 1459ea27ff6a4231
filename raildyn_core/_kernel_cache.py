"""numba's on-disk cache, keyed by the sources of all the compiled kernels together.

numba keys a cached function by the content of its own file only. The kernels call each other across
files (``integrate.rk4_run`` compiles ``models.nonlinear.rhs``, ``contact.normal_load`` and
``contact.polach`` into itself, and compiles in the status codes of ``status`` and the field layout of
``models.params.Params``), so an edit of
``polach.py`` alone left ``rk4_run`` loading its old machine code from the cache: old physics, silently.
Here the cache directory carries a hash of every kernel source: any edit of any of them starts a
fresh cache (one compilation, tens of seconds), and an unchanged tree loads as before.

The base directory is ``NUMBA_CACHE_DIR`` if set; else, in a source checkout (the package beside a
``pyproject.toml``), the checkout's ``.numba_cache/``: the directory that ``scripts/test``, ``scripts/serve``
and ``scripts/schemathesis`` set, so that ``raildyn``, ``python -m worker`` or a test run alone use the
cache the scripts filled (before, a plain ``raildyn run`` after ``scripts/test`` compiled again, 13 s);
else (an installed package) the user's cache directory, ``$XDG_CACHE_HOME/raildyn/numba`` or
``~/.cache/raildyn/numba``; else, none writable, ``__pycache__`` beside this package. It is configured
before numba is imported, through the environment, so that worker processes started from this one agree.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any

#: Files holding @njit kernels or the constants they compile in, relative to the package.
KERNEL_SOURCES = (
    "simulation/integrate.py", "simulation/linear_response.py", "post/safety.py", "models/nonlinear.py",
    "models/suspension.py", "models/params.py", "contact/flange.py", "contact/geometry.py", "contact/polach.py",
    "contact/normal_load.py", "contact/table_data.py", "contact/contact_search.py", "contact/table_load.py",
    "contact/table_kernel.py", "contact/laws.py", "track/random.py", "track/hermite.py", "status.py", "post/iir.py",
    "post/spectra.py",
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
        h.update(p.read_bytes())  # a missing file is an error: a moved kernel must not leave the key stale
    return h.hexdigest()[:16]


def default_base() -> Path:
    """The cache base when ``NUMBA_CACHE_DIR`` is unset (module docstring): one place per checkout or user."""
    pkg = Path(__file__).resolve().parent
    candidates = []
    if (pkg.parent / "pyproject.toml").is_file():
        candidates.append(pkg.parent / ".numba_cache")
    xdg = os.environ.get("XDG_CACHE_HOME")
    candidates.append((Path(xdg) if xdg else Path.home() / ".cache") / "raildyn" / "numba")
    candidates.append(pkg / "__pycache__")
    return next((c for c in candidates if _writable(c)), candidates[-1])


def configure() -> str:
    """Point numba's cache at a directory named after the kernel sources; returns it."""
    base = os.environ.get(_BASE_ENV) or os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        base = str(default_base())
    path = os.path.join(base, f"raildyn-kernels-{kernel_hash()}")
    os.environ[_BASE_ENV] = base
    os.environ["NUMBA_CACHE_DIR"] = path
    if "numba.core.config" in sys.modules:  # numba already imported: its config read the old value
        config: Any = sys.modules["numba.core.config"]
        config.CACHE_DIR = path
    return path
