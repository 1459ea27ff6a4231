"""The figure of a finished applicability-domain analysis: speed by amplitude, with the UIC 518 limits."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Response

from app.api.common import finished_result
from app.api.deps import StoreDep, TasksDep
from app.problems import responses

router = APIRouter(prefix="/analysis", tags=["analysis"])

KIND = "domain"  # the analysis routes' job kind
FIGURE_MEDIA = {"png": "image/png", "svg": "image/svg+xml"}


@router.get("/domain/{analysis_id}/figure.{fmt}", response_class=Response,
            responses={**responses(404, 409, 503), 200: {"content": {
                m: {"schema": {"type": "string", "format": "binary"}} for m in FIGURE_MEDIA.values()},
                "description": "the domain map: PNG or SVG bytes, by the extension"}})
def domain_figure(analysis_id: str, fmt: Literal["png", "svg"], store: StoreDep, tasks: TasksDep) -> Response:
    """Map of a finished domain analysis: the largest valid amplitude per case against speed (valid below),
    speeds above the linear critical speed, random-track verdicts, and the UIC 518 QN1 / QN2 alignment
    limits per speed band drawn in."""
    from raildyn_core.report.figures_analysis import render_domain_map

    _, result = finished_result(store, tasks, KIND, analysis_id, "domain analysis")
    track = result.get("request", {}).get("track", {}).get("type", "")
    model = result.get("request", {}).get("model", "nonlinear")
    return Response(render_domain_map(result, fmt, title=f"{track} track, judged on the {model} model"),
                    media_type=FIGURE_MEDIA[fmt])
