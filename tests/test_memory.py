"""raildyn_core.simulation.memory: a freed array's pages serve the next one instead of being faulted in afresh."""

from __future__ import annotations

import subprocess
import sys

import pytest

_CODE = """
import resource, sys
import numpy as np
from raildyn_core.simulation.memory import keep_freed_memory
if sys.argv[1] == "on":
    assert keep_freed_memory()
faults = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_minflt
a = np.ones(2_000_000)  # 16 MB, written and freed, like a run's output series
del a
f0 = faults()
b = np.ones(2_000_000)
print(faults() - f0)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_the_next_array_reuses_the_freed_pages():
    counts = {mode: int(subprocess.run([sys.executable, "-c", _CODE, mode], check=True, capture_output=True,
                                       text=True).stdout) for mode in ("off", "on")}
    # by default the 16 MB are faulted in again: at least one fault per 2 MB (transparent huge pages),
    # one per 4 kB page without them
    assert counts["off"] >= 16_000_000 // 2 ** 21, counts
    assert counts["on"] * 10 <= counts["off"], counts
