"""A fresh process's run path never imports scipy.signal, scipy.optimize or scipy.interpolate. scipy.signal was
a third of start-up (0.5 s of 2.3-3.0 s): the Wd filter (raildyn_core.post.iir), the Hann window and the peak search
replace it; the tests of comfort and spectra compare them with scipy.signal. scipy.optimize (0.35 s more than
numpy and scipy.linalg; scipy.interpolate loads it too) came from Hertz's brentq, now a Newton iteration that
tests/test_contact.py compares with brentq, and from the measured track's CubicSpline, now imported when a
measured track is built.

The EN 14363 assessment of the safety block (``raildyn_core.post.en14363``: a Butterworth low-pass and band-pass
run forward and backward) brought scipy.signal back, imported where its filters first run, after the
simulation: about 0.9 s once per process (a worker imports it in its warm-up, before forking). Until those
filters are compiled like the Wd filter, the tests below check that nothing else imports scipy.signal,
.optimize or .interpolate: the first import of each is traced to the module of ours that asked for it."""

from __future__ import annotations

import subprocess
import sys

# each first import of an off-path scipy package, by the innermost module of ours on the stack
_TRACE = """
import builtins, sys, traceback
_off = ("scipy.signal", "scipy.optimize", "scipy.interpolate")
_by: dict = {}
_real = builtins.__import__
def _traced(name, globals=None, locals=None, fromlist=(), level=0):
    key = ".".join(name.split(".")[:2])
    if key == "scipy" and fromlist:
        key = next((f"scipy.{f}" for f in fromlist if f"scipy.{f}" in _off), key)
    if key in _off and key not in sys.modules and key not in _by:
        ours = [f.filename for f in traceback.extract_stack() if "raildyn_core" in f.filename]
        _by[key] = ours[-1].split("raildyn_core")[-1].lstrip("/") if ours else "?"
    return _real(name, globals, locals, fromlist, level)
builtins.__import__ = _traced
"""
_OFF_PATH = """
print(sorted(f"{k} by {v}" for k, v in _by.items() if v != "en14363.py"))
"""

_TINY_RUN = _TRACE + """
import sys
import raildyn_core.simulation.simulate as s
from raildyn_core.schema.scenario import IsolatedTrack, Scenario
sim = s.simulate(Scenario(speed_kmh=100, track=IsolatedTrack(type="isolated", amplitude_mm=1.0), duration_s=0.05,
                          models=["linear", "nonlinear"]))
for name in ("linear", "nonlinear"):  # the comfort filter and the PSD's peak search ran for both models
    m = sim.result.models[name]
    assert m.comfort is not None and m.psd is not None, name
""" + _OFF_PATH

_WARMUP = _TRACE + """
import sys
import raildyn_core
raildyn_core.warmup()  # both models on an isolated defect and on a random track
""" + _OFF_PATH


def _off_path_modules(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_tiny_run_in_a_fresh_process_does_not_import_scipy_signal_optimize_or_interpolate():
    modules = _off_path_modules(_TINY_RUN)
    assert modules == "[]", f"scipy.signal, .optimize or .interpolate is on the run path again: {modules}"
    assert "scipy.signal by en14363.py" in _off_path_modules(_TINY_RUN.replace('if v != "en14363.py"', "")), \
        "the trace sees the import it lets through (the EN 14363 filters)"


def test_warmup_in_a_fresh_process_does_not_import_scipy_signal_optimize_or_interpolate():
    modules = _off_path_modules(_WARMUP)
    assert modules == "[]", f"scipy.signal, .optimize or .interpolate is on warmup's path again: {modules}"
