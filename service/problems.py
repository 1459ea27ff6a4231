"""A request refused, or a run failed, as the API answers it and a job stores it: a status, a readable
detail and the offending fields. Plain data and one exception; ``app.problems`` turns them into RFC 9457
problem responses, so a refusal raised in a worker's job (``service.deferred``) is served as the route's own.
"""

from __future__ import annotations

from pydantic import BaseModel, Field

from raildyn_core.errors import InputError, SimulationError
from raildyn_core.status import RunStatus


class FieldError(BaseModel):
    field: str = Field(description="dotted path of the field in the request, e.g. track.amplitude_mm")
    message: str = Field(description="why the value is refused")
    type: str = Field(description="machine-readable error type")


class ProblemError(Exception):
    """Raise from a route to answer a problem: ``raise ProblemError(409, "not finished yet")``."""

    def __init__(self, status: int, detail: str, errors: list[FieldError] | None = None,
                 headers: dict[str, str] | None = None) -> None:
        super().__init__(detail)
        self.status, self.detail, self.errors, self.headers = status, detail, errors, headers


def unprocessable(field: str, message: str, type_: str = "value_error") -> ProblemError:
    """A 422 naming one field: ``raise unprocessable("step_s", "below ...")``."""
    return ProblemError(422, f"{field}: {message}", [FieldError(field=field, message=message, type=type_)])


def numerical_failure(exc: SimulationError) -> bool:
    """A run whose inputs were valid failed numerically (divergence, non-finite state, wheel lift):
    not the caller's error. ``InputError`` kinds, and the unclassified ``SimulationError(message)`` that
    raise sites not yet given a kind still use, stay the caller's (422), as they were."""
    return not isinstance(exc, InputError) and exc.status != RunStatus.FAILED


def simulation_problem(exc: SimulationError) -> tuple[int, str]:
    """(HTTP status, detail) of a core error a synchronous route let through: 500 for a numerical
    failure (a job stores it as a failed result instead), 422 for a request the model cannot serve."""
    at = f" (t = {exc.t_s:.3f} s)" if exc.t_s is not None and f"{exc.t_s:.3f}" not in exc.message else ""
    if numerical_failure(exc):
        return 500, f"the model failed numerically, {exc.status.name.lower()}{at}: {exc.message}"
    return 422, exc.message + at
