"""Figures of a batch: ``GET /batches/{id}/figures/sweep.{png,svg}``, the response against speed and
against amplitude for each model with the validity boundary marked (:mod:`raildyn_core.report.figures_sweep`).
Drawn from the finished rows at each request (a fraction of a second); the batch report embeds it."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Path, Response

from app.api.deps import StoreDep
from app.api.routes.batches import _entries, _load
from app.api.routes.scenarios import FIGURE_MEDIA
from app.problems import responses
from service.problems import ProblemError

router = APIRouter(prefix="/batches", tags=["batches"])

#: The batch figures by name (one so far); declared as the path parameter's enum in OpenAPI.
BATCH_FIGURES = ("sweep",)
FigureName = Annotated[Literal["sweep"], Path(json_schema_extra={"enum": list(BATCH_FIGURES)})]


def sweep_rows(store, batch) -> list[dict]:
    return [{"scenario": e.scenario, "result": e.result} for e in _entries(store, batch, 0, len(batch.scenario_ids))
            if e.result is not None]


@router.get("/{batch_id}/figures/{name}.{fmt}", response_class=Response,
            responses={**responses(404, 409, 503), 200: {"content": {
                m: {"schema": {"type": "string", "format": "binary"}} for m in FIGURE_MEDIA.values()},
                "description": "the figure: PNG or SVG bytes, by the extension"}})
def batch_figure(batch_id: str, name: FigureName, fmt: Literal["png", "svg"], store: StoreDep) -> Response:
    """The sweep figure of a batch: carbody acceleration and largest creepage against speed (one curve per
    amplitude) and against amplitude (one per speed), linear solid, non-linear dashed, the scenarios
    where the linear model is invalid ringed and the validity boundary dotted. Drawn from the scenarios
    finished so far; 409 until two of them differ in speed or amplitude."""
    from raildyn_core.report.figures_sweep import is_sweep, points, render_sweep

    batch = _load(store, batch_id)
    rows = sweep_rows(store, batch)
    if not is_sweep(points(rows)):
        raise ProblemError(409, f"batch {batch_id}: {len(rows)} finished scenario(s), and a sweep figure needs two "
                                "that differ in speed or amplitude")
    return Response(render_sweep(rows, fmt, batch.title or f"batch {batch_id}"), media_type=FIGURE_MEDIA[fmt])
