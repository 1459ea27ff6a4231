"""raildyn_core: lateral dynamics of a 21-DOF passenger railway vehicle on straight track.

Linear model (Kalker's linear creep theory) versus non-linear model (Polach's creep forces with load
transfer and flange contact), after the paper cited in docs/physics.md#source.
"""

from raildyn_core._kernel_cache import configure as _configure_kernel_cache

__version__ = "0.1.0"

_configure_kernel_cache()  # before any kernel is compiled or loaded (see _kernel_cache)


def warmup() -> float:
    """Compile (or load from numba's cache) every kernel by tiny runs of both models, on an isolated defect
    and on a random track (its interpolation kernel); returns seconds. A worker calls it before forking,
    so that no work horse loads a kernel of its own."""
    import time

    from raildyn_core.schema.scenario import IsolatedTrack, RandomTrack, Scenario
    from raildyn_core.simulation.simulate import simulate

    t0 = time.perf_counter()
    for track in (IsolatedTrack(type="isolated", amplitude_mm=1.0), RandomTrack(type="random", quality="QN1")):
        simulate(Scenario(speed_kmh=100, track=track, duration_s=0.05))
    from raildyn_core.contact.en15302 import _nodes

    _nodes()  # made once here, not in each work horse that linearises on a profile
    # what the core imports where used (so that importing the API stays light): here, once before a fork
    import scipy.optimize  # noqa: F401  (critical speeds)
    import scipy.stats  # noqa: F401  (ensembles' confidence intervals)
    return time.perf_counter() - t0
