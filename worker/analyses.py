"""RQ job of the synchronous analyses (``service.deferred``): compute one on a cache miss and fill the cache
the waiting requests poll. It keeps no task record: the cache entry, or its stored failure, is the outcome."""

from __future__ import annotations

import logging
import time

from rq import get_current_job

from service.config import get_settings
from service.deferred import fill
from service.logging_json import job_event
from service.storage import Storage

log = logging.getLogger(__name__)


def warm_up() -> None:
    """Import this job's modules and run the analyses once (answers thrown away) in the worker before it
    forks: every work horse then inherits the imports (0.8 s of CPU a horse otherwise), the profile
    kernels and the default S1002/60E1 contact table, and matplotlib for the tornado chart."""
    t0 = time.perf_counter()
    # the package loads its names on first use: these, which no call below loads, before the fork too
    from raildyn_core.analysis import critical_speed, domain, frequency_response, modes, root_locus  # noqa: F401
    from raildyn_core.analysis.conicity import ConicityRequest, conicity
    from raildyn_core.analysis.stochastic import StochasticRequest, stochastic
    from raildyn_core.report import figures_analysis  # noqa: F401
    from raildyn_core.schema.contact_geometry import ContactGeometry

    modes(150.0, None, ContactGeometry())
    conicity(ConicityRequest())
    stochastic(StochasticRequest.model_validate({"speed_kmh": 160, "track": {"type": "random", "quality": "QN1"}}))
    # the non-linear model's kernels on a contact table (the core's warm-up runs the paper's cone only)
    from raildyn_core.schema.scenario import Scenario
    from raildyn_core.simulation.simulate import simulate

    simulate(Scenario.model_validate({"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1.0},
                                      "duration_s": 0.05, "contact_geometry": {}, "models": ["nonlinear"]}))
    log.info("analyses warmed up in %.1f s", time.perf_counter() - t0)


def run_analysis(name: str, key: str, request: str) -> dict:
    """Compute the analysis ``name`` of the request JSON into its cache entry ``key``."""
    job = get_current_job()
    if job is None:
        raise RuntimeError("run_analysis runs inside an RQ job")
    t0 = time.monotonic()
    outcome = fill(Storage(job.connection, get_settings().key_prefix), name, key, request)
    duration = time.monotonic() - t0
    job_event(log, f"analysis_{outcome}", name, key, job.id, msg=f"{name} {key}: {outcome} in {duration:.2f} s",
              duration_s=round(duration, 4))
    return {"analysis": name, "key": key, "outcome": outcome}
