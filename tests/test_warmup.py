"""A worker warms the core up before it forks: no scenario run may then compile or load a kernel of its own
(each forked work horse would pay for it again, and lose it when it exits)."""

from __future__ import annotations

import json
import subprocess
import sys

_CODE = """
import json, sys
import numpy as np
from numba.core.registry import CPUDispatcher
import raildyn_core
raildyn_core.warmup()
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate

def signatures():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("raildyn_core"):
            for attr, obj in vars(mod).items():
                if isinstance(obj, CPUDispatcher):
                    out[f"{obj.py_func.__module__}.{obj.py_func.__name__}"] = len(obj.signatures)
    return out

before = signatures()
x = np.arange(0.0, 400.0, 0.5)
tracks = [{"type": "harmonic", "amplitude_mm": 1.0, "wavelength_m": 50.0},
          {"type": "isolated", "amplitude_mm": 3.0},
          {"type": "random", "quality": "QN2", "seed": 4},
          {"type": "measured", "x_m": x.tolist(), "zeta_mm": np.sin(x / 7.0).tolist()}]
for track in tracks:
    for rate in (200.0, 90.0):
        simulate(Scenario(speed_kmh=140, track=track, duration_s=3, sample_rate_hz=rate))
print(json.dumps({"before": before, "after": signatures()}))
"""


def test_no_scenario_run_compiles_a_kernel_after_warmup():
    out = subprocess.run([sys.executable, "-c", _CODE], check=True, capture_output=True, text=True).stdout
    sig = json.loads(out.strip().splitlines()[-1])
    assert len(sig["before"]) >= 10  # the scan sees the kernels
    grown = {k: (sig["before"].get(k, 0), n) for k, n in sig["after"].items() if n != sig["before"].get(k, 0)}
    assert grown == {}, f"kernels compiled or loaded after warmup (signatures before, after): {grown}"
