"""raildyn_core: lateral dynamics of a 21-DOF passenger railway vehicle on straight track.

Linear model (Kalker's linear creep theory) versus non-linear model (Polach's creep forces with load
transfer and flange contact), after the paper cited in docs/physics.md#source.
"""

__version__ = "0.1.0"


def warmup() -> float:
    """Compile (or load from numba's cache) every kernel by a tiny run of both models; returns seconds."""
    import time

    from .scenario import Scenario
    from .simulate import simulate

    t0 = time.perf_counter()
    simulate(Scenario(speed_kmh=100, track={"type": "isolated", "amplitude_mm": 1.0}, duration_s=0.05))
    return time.perf_counter() - t0
