"""A fresh process's run path never imports scipy.signal: its import was a third of start-up (0.5 s of
2.3-3.0 s). The Wd filter (raildyn_core.iir), the Hann window and the peak search replace it; the tests of
comfort and spectra compare them with scipy.signal."""

from __future__ import annotations

import subprocess
import sys

_TINY_RUN = """
import sys
import raildyn_core.simulate as s
from raildyn_core.scenario import IsolatedTrack, Scenario
sim = s.simulate(Scenario(speed_kmh=100, track=IsolatedTrack(type="isolated", amplitude_mm=1.0), duration_s=0.05,
                          models=["linear", "nonlinear"]))
for name in ("linear", "nonlinear"):  # the comfort filter and the PSD's peak search ran for both models
    m = sim.result.models[name]
    assert m.comfort is not None and m.psd is not None, name
print(sorted(k for k in sys.modules if k == "scipy.signal" or k.startswith("scipy.signal.")))
"""


def test_a_tiny_run_in_a_fresh_process_does_not_import_scipy_signal():
    out = subprocess.run([sys.executable, "-c", _TINY_RUN], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"scipy.signal is on the run path again: {out.stdout.strip()}"
