"""Errors as RFC 9457 problem details (``application/problem+json``).

Every error the API answers has ``type``, ``title``, ``status`` and a readable ``detail``; validation
errors add ``errors``, one entry per offending field, each naming the field by its dotted path in the
request (``track.amplitude_mm``, ``scenarios.3.speed_kmh``) and the reason.
"""

from __future__ import annotations

import logging
import re
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import TimeoutError as RedisTimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException

from raildyn_core.errors import SimulationError

# the core's error type for a size limit of the service, answered with 413
from raildyn_core.schema.scenario import LIMIT_EXCEEDED
from raildyn_core.track import TRACK_TAGS
from service.problems import FieldError, ProblemError, simulation_problem
from service.storage.blobs import BlobError, BlobUnavailable

log = logging.getLogger(__name__)

PROBLEM_JSON = "application/problem+json"

#: Track types (the core's registry): the discriminator tag pydantic puts in the location of a track field.
_TRACK_TAGS = frozenset(TRACK_TAGS)
#: The labels pydantic puts in an error's location for the branch of a plain union that failed
#: (``literal['paper']``, ``function-after[_play(), ContactGeometry]``, ``str``, ``PointTable``): not fields.
_BRANCH = re.compile(r"^(literal\[.*\]|function-(after|before|wrap|plain)\[.*\]|str|int|float|bool|none|"
                     r"list\[.*\]|dict\[.*\]|[A-Z][A-Za-z0-9]*)$")
#: A branch that failed on the input's type only: the input was meant for another branch
_WRONG_BRANCH = frozenset({"literal_error", "string_type", "int_type", "float_type", "bool_type", "none_required",
                           "list_type", "dict_type", "model_type", "model_attributes_type", "is_instance_of"})


def _meant_branches(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Drop the errors of the union branches the input was not meant for: ``{"contact_geometry": {...}}`` with
    a bad gauge failed both as the literal "paper" (wrong type) and as a geometry (the reason); a point table
    failed as a CSV profile only by its shape (``csv`` missing, ``y_mm`` extra). A branch that failed on
    type or shape alone goes when a sibling failed on something else; when all did, each says what it takes."""
    branches: dict[tuple[Any, ...], dict[str, bool]] = {}  # prefix -> branch label -> failed on shape only
    levels = []  # per error: the (prefix, label) of every union branch on its path (unions nest)
    for e in errors:
        loc = tuple(e.get("loc", ()))
        mine = [(loc[:i], x) for i, x in enumerate(loc) if isinstance(x, str) and _BRANCH.match(x)]
        for prefix, label in mine:
            i = len(prefix)
            shape = (len(loc) == i + 1 and e.get("type") in _WRONG_BRANCH) or (
                len(loc) == i + 2 and e.get("type") in ("missing", "extra_forbidden"))
            labels = branches.setdefault(prefix, {})
            labels[label] = labels.get(label, True) and shape
        levels.append(mine)
    return [e for e, mine in zip(errors, levels, strict=True)
            if not any(branches[p][b] and not all(branches[p].values()) for p, b in mine)]


class Problem(BaseModel):
    """An RFC 9457 problem detail."""

    type: str = Field(default="about:blank", description="problem type URI")
    title: str = Field(description="short summary of the problem type")
    status: int = Field(description="HTTP status code")
    detail: str = Field(description="explanation of this occurrence")
    instance: str | None = Field(default=None, description="path of the request")
    errors: list[FieldError] | None = Field(default=None, description="per-field reasons (422, 413)")


def problem_response(request: Request, status: int, detail: str, errors: list[FieldError] | None = None,
                     headers: dict[str, str] | None = None, title: str | None = None) -> JSONResponse:
    body = Problem(title=title or HTTPStatus(status).phrase, status=status, detail=detail,
                   instance=request.url.path, errors=errors)
    return JSONResponse(body.model_dump(exclude_none=True), status_code=status, media_type=PROBLEM_JSON,
                        headers=headers)


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses=`` entry documenting the given problem statuses (``document`` gives them
    their problem+json content)."""
    return {c: {"description": HTTPStatus(c).phrase} for c in codes}


def document(schema: dict[str, Any]) -> dict[str, Any]:
    """Make the OpenAPI document say what the handlers answer: every 4xx/5xx response is
    ``application/problem+json`` with the ``Problem`` schema (FastAPI's own 422 schema is dropped), and
    a request body that is not even text is a 400."""
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    problem = Problem.model_json_schema(ref_template="#/components/schemas/{model}")
    components.update(problem.pop("$defs", {}))
    components["Problem"] = problem
    ref = {"$ref": "#/components/schemas/Problem"}
    for path_item in schema.get("paths", {}).values():
        for op in path_item.values():
            responses_ = op["responses"]
            if "requestBody" in op:  # refused before validation: not JSON (with the position), too large
                responses_.setdefault("400", {"description": "Bad Request: malformed JSON (its line and column)"})
                responses_.setdefault("413", {"description": "Content Too Large: body beyond "
                                                             "RAILDYN_MAX_BODY_BYTES, or the request beyond a limit"})
            if op.get("security"):
                responses_.setdefault("401", {
                    "description": "Unauthorized: the server has API keys and none valid was sent",
                    "headers": {"WWW-Authenticate": {"schema": {"type": "string"}, "description": "Bearer"}}})
            if "202" in responses_:  # queues work
                responses_.setdefault("429", {
                    "description": "Too Many Requests: this API key's unfinished tasks are at its cap",
                    "headers": {"Retry-After": {"schema": {"type": "integer"}, "description": "seconds"}}})
            for code, resp in op.get("responses", {}).items():
                if code[0] in "45":
                    resp["content"] = {PROBLEM_JSON: {"schema": ref}}
    for name in ("HTTPValidationError", "ValidationError"):
        components.pop(name, None)
    return schema


def field_errors(errors: list[dict[str, Any]]) -> list[FieldError]:
    """pydantic's errors as ``FieldError``: the location as a dotted path without the request part
    (body/query/path) and without the track-type tag pydantic adds, the message without its prefix."""
    out = []
    for e in _meant_branches(errors):
        loc = [str(x) for x in e.get("loc", ())]
        if loc and loc[0] in ("body", "query", "path", "header"):
            loc = loc[1:] or loc[:1]
        loc = [x for i, x in enumerate(loc) if not (i and loc[i - 1] == "track" and x in _TRACK_TAGS)]
        loc = [x for x in loc if not _BRANCH.match(x)] or loc
        msg = str(e.get("msg", "invalid"))
        msg = msg.removeprefix("Value error, ").removeprefix("Assertion failed, ")
        inner = (e.get("ctx") or {}).get("field")  # a validator naming a field below its own location
        if inner:
            loc = [x for x in loc if x != "body"] + str(inner).split(".")
        out.append(FieldError(field=".".join(loc) or "body", message=msg, type=str(e.get("type", ""))))
    return out


def _summary(errors: list[FieldError]) -> str:
    head = "; ".join(f"{e.field}: {e.message}" for e in errors[:5])
    return head + (f"; and {len(errors) - 5} more" if len(errors) > 5 else "")


def _json_position(error: dict[str, Any], doc: Any) -> str:
    """'malformed JSON at line L, column C (character N): reason' from FastAPI's json_invalid error."""
    loc = error.get("loc", ())
    pos = loc[-1] if loc and isinstance(loc[-1], int) else None
    reason = (error.get("ctx") or {}).get("error", "invalid JSON")
    if pos is None:
        return f"malformed JSON: {reason}"
    where = f"character {pos}"
    if isinstance(doc, str | bytes):
        text = doc if isinstance(doc, str) else doc.decode("utf-8", "replace")
        line = text.count("\n", 0, pos) + 1
        col = pos - (text.rfind("\n", 0, pos) + 1) + 1
        where = f"line {line}, column {col} ({where})"
    return f"malformed JSON at {where}: {reason}"


def _leaf_routes(routes: list[Any]) -> list[Any]:
    """The endpoint routes under ``routes``: FastAPI keeps included routers as nodes of their own."""
    out = []
    for r in routes:
        inner = getattr(r, "original_router", None)
        out += _leaf_routes(inner.routes) if inner is not None else [r]
    return out


def _allowed_methods(request: Request) -> set[str]:
    """Every method some route answers at this path (the routers are included without extra prefixes)."""
    path = request.scope.get("path", "")
    methods: set[str] = set()
    for route in _leaf_routes(request.app.router.routes):
        regex = getattr(route, "path_regex", None)
        if regex is not None and regex.match(path):
            methods |= set(getattr(route, "methods", None) or ())
    return methods


def install(app: FastAPI) -> None:
    """Register the handlers that turn every error into a problem detail."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        raw = list(exc.errors())
        if raw and raw[0].get("type") == "json_invalid":  # not JSON at all: a 400 with where it broke
            return problem_response(request, 400, _json_position(raw[0], exc.body))
        errors = field_errors(raw)
        too_large = bool(errors) and all(e.type == LIMIT_EXCEEDED for e in errors)
        return problem_response(request, 413 if too_large else 422, _summary(errors), errors)

    @app.exception_handler(ProblemError)
    async def _problem(request: Request, exc: ProblemError) -> JSONResponse:
        return problem_response(request, exc.status, exc.detail, exc.errors, exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).description
        headers = dict(getattr(exc, "headers", None) or {})
        if exc.status_code == 405:  # Starlette lists only the first matching route's methods
            headers["Allow"] = ", ".join(sorted(_allowed_methods(request)))
        return problem_response(request, exc.status_code, detail, headers=headers)

    @app.exception_handler(SimulationError)
    async def _simulation(request: Request, exc: SimulationError) -> JSONResponse:
        status, detail = simulation_problem(exc)
        return problem_response(request, status, detail)

    @app.exception_handler(BlobError)
    async def _blob(request: Request, exc: BlobError) -> JSONResponse:
        if isinstance(exc, BlobUnavailable):  # permission, full disk, a network store's time-out
            log.warning("blob store unavailable: %s", exc)
            return problem_response(request, 503, f"the blob store is unavailable: {exc}; try again later",
                                    headers={"Retry-After": "5"}, title="Blob store unavailable")
        # missing or corrupt: gone, and the record says so; a resubmission runs the scenario again
        return problem_response(request, 410, f"the stored data is gone: {exc.reason} ({exc.key}); the record "
                                              "says so (data_lost), and resubmitting the request runs it again",
                                title="Stored data gone")

    @app.exception_handler(RedisConnectionError)
    @app.exception_handler(RedisTimeoutError)
    async def _redis_down(request: Request, exc: Exception) -> JSONResponse:
        log.warning("Redis unreachable: %s", exc)
        return problem_response(request, 503, f"the job store (Redis) is unreachable: {exc}",
                                headers={"Retry-After": "5"})
