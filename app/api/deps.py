"""Dependencies shared by the routes, as ``Annotated`` aliases, and the checks every protected route runs
(``PROTECTED``: the API key, then the ids in the path)."""

from __future__ import annotations

import hashlib
import hmac
import re
from typing import Annotated

from fastapi import Depends, Request, Security, params
from fastapi.dependencies.utils import get_flat_params
from fastapi.params import Depends as DependsParam
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from app.quota import current_owner
from app.tasks import TaskQueue
from service.config import Settings
from service.problems import FieldError, ProblemError
from service.storage import Storage


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_tasks(request: Request) -> TaskQueue:
    return request.app.state.tasks


SettingsDep = Annotated[Settings, Depends(get_settings)]
TasksDep = Annotated[TaskQueue, Depends(get_tasks)]


def get_store(tasks: TasksDep) -> Storage:
    return tasks.store


StoreDep = Annotated[Storage, Depends(get_store)]

# ---------------------------------------------------------------- API keys

#: Declared in the OpenAPI document as the bearer scheme "ApiKey": Swagger UI's Authorize button sends it.
bearer = HTTPBearer(auto_error=False, scheme_name="ApiKey",
                    description="One of the keys in RAILDYN_API_KEYS, sent as `Authorization: Bearer <key>`. "
                                "Not needed when the server has no keys set (development).")

#: Owner of the work submitted without authentication (no keys configured).
ANONYMOUS = "anonymous"


def owner_of(key: str) -> str:
    """The name work is counted under for a key: a digest, so Redis never holds the key itself."""
    return "key-" + hashlib.sha256(key.encode()).hexdigest()[:16]


async def require_key(request: Request,
                      credentials: Annotated[HTTPAuthorizationCredentials | None, Security(bearer)]) -> str:
    """The caller's owner name; 401 (``WWW-Authenticate: Bearer``) without a valid key when keys are set.

    Async on purpose: it sets ``app.quota.current_owner`` in the request's own context, which the route
    and ``TaskQueue.submit`` (run in a worker thread with a copy of that context) then see.
    """
    keys = request.app.state.settings.api_key_list
    if not keys:
        current_owner.set(ANONYMOUS)
        return ANONYMOUS
    given = credentials.credentials if credentials is not None else ""
    # compare with every key, in constant time each: neither timing nor order tells which matched
    ok = False
    for k in keys:
        ok |= hmac.compare_digest(given.encode(), k.encode())
    if not ok:
        detail = ("an API key is required: send 'Authorization: Bearer <key>'" if credentials is None
                  else "the API key is not valid")
        raise ProblemError(401, detail, headers={"WWW-Authenticate": 'Bearer realm="raildyn"'})
    owner = owner_of(given)
    current_owner.set(owner)
    return owner


# ---------------------------------------------------------------- ids in paths

#: What the service issues as ids (the first 32 hex digits of a SHA-256).
ID_PATTERN = re.compile(r"[0-9a-f]{32}")
_KINDS = {"scenario_id": "scenario", "batch_id": "batch", "analysis_id": "analysis"}


async def check_path_ids(request: Request) -> None:
    """Every ``*_id`` path parameter must look like an issued id, else 404: such ids never reach a
    Redis key (``abc:result`` would name another key) and cannot exist. Async because it does no I/O:
    as a plain def it would cost every request, the status poll included, a hop to the thread pool."""
    for name, value in request.path_params.items():
        if name.endswith("_id") and not ID_PATTERN.fullmatch(str(value)):
            raise ProblemError(404, f"no {_KINDS.get(name, name.removesuffix('_id'))} with id {value!r}: "
                                    "ids are 32 lower-case hexadecimal characters")


async def known_query(request: Request) -> None:
    """A query parameter the operation does not declare is a 422 naming it: ignored, a misspelt
    ``speed_kmh`` would silently give the default speed's answer. Async for the reason of
    ``check_path_ids``: as a plain def it sent every request to the thread pool, which halved the status
    poll's throughput (bench/bench_service.py --only poll)."""
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None or not request.query_params:
        return
    declared = {f.alias for f in get_flat_params(dependant) if isinstance(f.field_info, params.Query)}
    unknown = sorted(set(request.query_params) - declared)
    if unknown:
        known = ", ".join(sorted(declared)) or "none"
        raise ProblemError(422, f"unknown query parameter {', '.join(unknown)} (this operation takes: {known})",
                           [FieldError(field=name, message=f"not a query parameter of this operation (it takes: "
                                       f"{known})", type="extra_forbidden") for name in unknown])
    pairs = request.query_params.multi_items()
    if len(pairs) > len(request.query_params):  # every query parameter here takes one value; the last would win
        twice = sorted({k for k, _ in pairs if len(request.query_params.getlist(k)) > 1})
        raise ProblemError(422, f"query parameter {', '.join(twice)} given more than once",
                           [FieldError(field=name, message="given more than once: this parameter takes one value",
                                       type="too_long") for name in twice])


async def protect(request: Request,
                  credentials: Annotated[HTTPAuthorizationCredentials | None, Security(bearer)]) -> str:
    """The three checks of every protected request in one dependency, the key first, so a request without
    one is a 401 whatever else it holds. One: FastAPI's resolution of each dependency cost the status poll
    about 20 us of CPU (bench/bench_service.py --only poll)."""
    owner = await require_key(request, credentials)
    await check_path_ids(request)
    await known_query(request)
    return owner


#: Router dependencies of every endpoint but /health (``include_router(..., dependencies=PROTECTED)``).
PROTECTED: list[DependsParam] = [Depends(protect)]
