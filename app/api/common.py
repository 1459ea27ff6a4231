"""Route helpers shared by the resources that queue tasks."""

from __future__ import annotations

import re
from typing import Any

from fastapi import Request, Response
from pydantic import BeforeValidator

from app.models import TaskAccepted
from app.tasks import TaskQueue
from service.problems import ProblemError
from service.storage import NewTask, Record, Storage, TaskStatus

_WHOLE = re.compile(r"-?[0-9]+")


def _whole_number(v: Any) -> Any:
    # pydantic's lax int takes "0.0", " 3 " and "1_000" from a query string; the document says integer
    if isinstance(v, str) and not _WHOLE.fullmatch(v):
        raise ValueError(f"{v!r} is not a whole number written in digits")
    return v


#: An integer query parameter's digits-only rule: ``Annotated[int, Query(...), WHOLE]`` (after the Query, so
#: that its bounds stay the schema's minimum and maximum).
WHOLE = BeforeValidator(_whole_number)

#: the formats of the figure routes and their media types
FIGURE_MEDIA = {"png": "image/png", "svg": "image/svg+xml"}


def figure_response(description: str) -> dict[str, Any]:
    """The OpenAPI 200 entry of a figure route: PNG or SVG bytes, by the extension."""
    return {"content": {m: {"schema": {"type": "string", "format": "binary"}} for m in FIGURE_MEDIA.values()},
            "description": description}


def finished_result(store: Storage, tasks: TaskQueue, kind: str, task_id: str, noun: str
                    ) -> tuple[Record, dict[str, Any]]:
    """The record and result document of a finished task; 404 when there is none, 409 while it is not
    finished or when it failed (``noun`` names the task in the message: "scenario", "domain analysis")."""
    rec = tasks.load(kind, task_id)
    if rec is None:
        raise ProblemError(404, f"no {noun} with id {task_id!r}")
    if rec.status == TaskStatus.FAILED:
        raise ProblemError(409, f"{noun} {task_id} failed: {rec.error}")
    result = store.result(kind, task_id) if rec.status == TaskStatus.FINISHED else None
    if result is None:
        raise ProblemError(409, f"{noun} {task_id} is {rec.status.value}, not finished yet "
                                f"(progress {rec.progress:.0%})")
    return rec, result


def accept(tasks: TaskQueue, task: NewTask, response: Response, location: str) -> TaskAccepted:
    """Submit one task (or find it stored already); the 202 body, with the task's ``Location``."""
    (created,) = tasks.submit([task])
    rec = tasks.store.get(task.kind, task.id)
    response.headers["Location"] = location
    return TaskAccepted(id=task.id, status=rec.status if rec else TaskStatus.QUEUED, deduplicated=not created)


def location(request: Request, name: str, **params: str) -> str:
    """``Location`` of a created resource: ``RAILDYN_BASE_URL`` + its path when the base URL is set, else a
    relative reference (``/scenarios/{id}``, RFC 9110 10.2.2). Never built from the request's ``Host``
    header, which any client sets (a forged Host was echoed into Location)."""
    path = request.scope.get("root_path", "") + str(request.app.url_path_for(name, **params))
    base = request.app.state.settings.base_url.rstrip("/")
    return base + path if base else path
