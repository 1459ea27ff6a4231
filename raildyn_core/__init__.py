"""raildyn_core: lateral dynamics of a 21-DOF passenger railway vehicle on straight track.

Linear model (Kalker's linear creep theory) versus non-linear model (Polach's creep forces with load
transfer and flange contact), after the paper cited in docs/physics.md#source.
"""

from ._kernel_cache import configure as _configure_kernel_cache

__version__ = "0.1.0"

_configure_kernel_cache()  # before any kernel is compiled or loaded (see _kernel_cache)


def warmup() -> float:
    """Compile (or load from numba's cache) every kernel by a tiny run of both models; returns seconds."""
    import time

    from .scenario import IsolatedTrack, Scenario
    from .simulate import simulate

    t0 = time.perf_counter()
    simulate(Scenario(speed_kmh=100, track=IsolatedTrack(type="isolated", amplitude_mm=1.0), duration_s=0.05))
    return time.perf_counter() - t0
