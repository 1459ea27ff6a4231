"""A fresh process's run path never imports scipy.signal, scipy.optimize or scipy.interpolate. scipy.signal was
a third of start-up (0.5 s of 2.3-3.0 s): the Wd filter (raildyn_core.iir), the Hann window and the peak search
replace it; the tests of comfort and spectra compare them with scipy.signal. scipy.optimize (0.35 s more than
numpy and scipy.linalg; scipy.interpolate loads it too) came from Hertz's brentq, now a Newton iteration that
tests/test_contact.py compares with brentq, and from the measured track's CubicSpline, now imported when a
measured track is built."""

from __future__ import annotations

import subprocess
import sys

_OFF_PATH = """
off = ("scipy.signal", "scipy.optimize", "scipy.interpolate")
print(sorted({".".join(k.split(".")[:2]) for k in sys.modules} & set(off)))
"""

_TINY_RUN = """
import sys
import raildyn_core.simulate as s
from raildyn_core.scenario import IsolatedTrack, Scenario
sim = s.simulate(Scenario(speed_kmh=100, track=IsolatedTrack(type="isolated", amplitude_mm=1.0), duration_s=0.05,
                          models=["linear", "nonlinear"]))
for name in ("linear", "nonlinear"):  # the comfort filter and the PSD's peak search ran for both models
    m = sim.result.models[name]
    assert m.comfort is not None and m.psd is not None, name
""" + _OFF_PATH

_WARMUP = """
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


def test_warmup_in_a_fresh_process_does_not_import_scipy_signal_optimize_or_interpolate():
    modules = _off_path_modules(_WARMUP)
    assert modules == "[]", f"scipy.signal, .optimize or .interpolate is on warmup's path again: {modules}"
