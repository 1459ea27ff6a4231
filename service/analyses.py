"""The synchronous analyses' computations, as plain functions of the request JSON: what a route of
``app.api.routes`` answers and what the worker (``worker.analyses``) computes on a cache miss
(``service.deferred``). A request the core refuses is a ``ProblemError`` (422 naming the field), the same
in the route and in the job, so a job's refusal is served as the route's own.

Each function returns the JSON document the route serves (``COMPUTE``); its cache key is the route's
(``service.deferred.Deferred``).
"""

from __future__ import annotations

import base64
import re
from collections.abc import Callable
from typing import Any

from pydantic import Field

from raildyn_core.errors import SimulationError
from raildyn_core.request_base import JsonInt
from raildyn_core.schema.scenario import Request, fingerprint
from service.analysis_requests import CriticalSpeedRequest, GeometryField, ModesRequest, SpeedKmh, VehicleOverrides
from service.problems import FieldError, ProblemError, numerical_failure, unprocessable
from service.storage import Storage

#: request JSON and the store (the tornado chart reads and fills the sensitivity's entry) -> the answer
Compute = Callable[[str, Storage], dict[str, Any]]

DEFAULT_SPEED_KMH = 200.0
#: A refusal's message that starts with the dotted field it is about ("track.fade_in_m: ...").
_FIELD = re.compile(r"[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)*")


class SensitivityRequest(Request):
    # strict like the scenario: a JSON true is not a seed and "200" is not a speed
    vehicle: VehicleOverrides
    speed_kmh: SpeedKmh = Field(default=DEFAULT_SPEED_KMH, description="speed of the ride-comfort evaluation "
                                                                        "on a QN1 track, km/h")
    seed: JsonInt = Field(default=0, ge=0, le=2**32 - 1, description="seed of the QN1 track (sets only the comfort "
                                                                 "value's scale K, not the elasticities)")
    contact_geometry: GeometryField  # on a profile pair: also the elasticities to gauge, inclination, ...


def sensitivity_key(req: SensitivityRequest) -> str:
    """The cache key of a sensitivity request: the paper's as before the geometry existed (answers cached
    earlier stay valid); a profile pair's adds it."""
    return fingerprint(req.model_dump(mode="json", exclude={"contact_geometry"} if req.contact_geometry == "paper"
                                      else None))


def call(field: str, fn: Callable[..., dict], *args: Any) -> dict:
    """Run a core analysis; a ValueError (inputs the linear model cannot use) is a 422 on ``field``."""
    try:
        return fn(*args)
    except ValueError as e:
        raise ProblemError(422, f"{field}: {e}", [FieldError(field=field, message=str(e),
                                                             type="value_error")]) from None


def modes_answer(speed_kmh: float, vehicle: dict[str, float], geometry: Any = "paper") -> dict[str, Any]:
    from raildyn_core.analysis import modes

    # with the default vehicle only the speed can be at fault
    field = "vehicle" if vehicle else "contact_geometry" if geometry != "paper" else "speed_kmh"
    return {"speed_kmh": speed_kmh, **call(field, modes, speed_kmh, vehicle or None, geometry)}


def _modes(request: str, store: Storage) -> dict[str, Any]:
    req = ModesRequest.model_validate_json(request)
    return modes_answer(req.speed_kmh, req.vehicle, req.contact_geometry)


def _critical_speed(request: str, store: Storage) -> dict[str, Any]:
    from raildyn_core.analysis import critical_speed

    req = CriticalSpeedRequest.model_validate_json(request)
    field = "vehicle" if req.vehicle else "contact_geometry"
    return call(field, lambda: critical_speed(req.vehicle or None, contact_geometry=req.contact_geometry))


def sensitivity_answer(req: SensitivityRequest) -> dict[str, Any]:
    from raildyn_core.analysis.sensitivity import sensitivity

    try:
        found = sensitivity(req.vehicle or None, req.speed_kmh, seed=req.seed, contact_geometry=req.contact_geometry)
    except ValueError as e:  # a vehicle the linear model cannot use (no critical mode crossing ...)
        field = "contact_geometry" if str(e).startswith("contact_geometry") else "vehicle"
        msg = str(e) if str(e).startswith(field) else f"{field}: {e}"
        raise ProblemError(422, msg, [FieldError(field=field, message=str(e), type="value_error")]) from None
    found.pop("wall_time_s", None)  # the cached answer is not timed again
    return found


def _sensitivity(request: str, store: Storage) -> dict[str, Any]:
    return sensitivity_answer(SensitivityRequest.model_validate_json(request))


def tornado_title(req: SensitivityRequest) -> str:
    return "paper vehicle" if not req.vehicle else "vehicle " + ", ".join(f"{k} = {v:g}" for k, v in
                                                                          sorted(req.vehicle.items()))


def _tornado(fmt: str) -> Compute:
    def render(request: str, store: Storage) -> dict[str, Any]:
        from raildyn_core.report.figures_analysis import render_tornado

        req = SensitivityRequest.model_validate_json(request)
        key = sensitivity_key(req)  # the sensitivity route's own entry
        sens = store.cached("sensitivity", key)
        if sens is None:
            sens = sensitivity_answer(req)
            store.put_cached("sensitivity", key, sens)
        # bytes in a JSON cache entry: base64 (a tornado chart is tens of kB)
        return {"figure": base64.b64encode(render_tornado(sens, fmt, title=tornado_title(req))).decode()}
    return render


def _stochastic(request: str, store: Storage) -> dict[str, Any]:
    from raildyn_core.analysis.stochastic import StochasticRequest
    from raildyn_core.analysis.stochastic import stochastic as spectral

    try:
        return spectral(StochasticRequest.model_validate_json(request))
    except (ValueError, SimulationError) as e:
        if isinstance(e, SimulationError) and numerical_failure(e):
            raise  # a 500 (problems.simulation_problem): the inputs were valid
        field, _, why = str(e).partition(": ")
        if not (why and _FIELD.fullmatch(field)):  # a message that does not start with the field it is about
            field, why = ("track.type" if "random track" in str(e) else "speed_kmh"), str(e)
        raise unprocessable(field, why) from None


def _conicity(request: str, store: Storage) -> dict[str, Any]:
    from raildyn_core.analysis.conicity import ConicityRequest
    from raildyn_core.analysis.conicity import conicity as en15302

    try:
        return en15302(ConicityRequest.model_validate_json(request))
    except ValueError as e:  # profiles that pass their checks but do not form a pair (no contact, no centre)
        field, _, why = str(e).partition(": ")
        raise unprocessable(field if why else "wheel_profile", why or str(e)) from None


#: The computation of each deferred analysis, by its cache name (``service.deferred``).
COMPUTE: dict[str, Compute] = {
    "modes": _modes, "critical-speed": _critical_speed, "sensitivity": _sensitivity,
    "tornado-png": _tornado("png"), "tornado-svg": _tornado("svg"), "stochastic": _stochastic,
    "conicity": _conicity,
}
