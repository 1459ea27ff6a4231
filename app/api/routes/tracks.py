"""Stored track recordings: ``POST /tracks`` (CSV text with its column mapping), listing, GET, DELETE.
Parsing and cleaning: ``raildyn_core.track.recording``; storage and admission: ``app.storage.tracks``."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Response

from app.api.deps import StoreDep
from app.api.listing import DEFAULT_LIMIT, LimitQuery, OffsetQuery
from app.problems import FieldError, ProblemError, responses
from app.quota import current_owner
from app.storage import tracks as storage_tracks
from raildyn_core.track.recording import RecordingError, RecordingMapping, import_recording, verdict_at

router = APIRouter(prefix="/tracks", tags=["tracks"])


def _refusal(e: RecordingError) -> ProblemError:
    if e.too_large:
        return ProblemError(413, str(e))
    field = "csv" if e.row is not None or e.field is None else e.field
    msg = str(e)
    return ProblemError(422, msg, [FieldError(field=field, message=msg, type="value_error")])


@router.post("", status_code=201, responses=responses(413, 422, 503))
def upload_track(body: RecordingMapping, response: Response, store: StoreDep) -> dict[str, Any]:
    """Parse, clean and store a recording; 201 with its id, length, step, what the cleaning did and
    the quality per 200 m section. The same parsed track uploaded again by the same key is the same
    track. Nothing is stored when the upload is refused (422 naming row and column; 413 beyond the
    size limit, ``raildyn_core.track.recording.MAX_CSV_BYTES``)."""
    try:
        doc = import_recording(body)
    except RecordingError as e:
        raise _refusal(e) from None
    owner = current_owner.get() or "anonymous"
    tid, created = storage_tracks.store_track(store, owner, doc)
    response.headers["Location"] = f"/tracks/{tid}"
    return storage_tracks.public(doc, tid) | {"deduplicated": not created}


@router.get("", responses=responses(503))
def list_tracks(store: StoreDep, offset: OffsetQuery = 0, limit: LimitQuery = DEFAULT_LIMIT) -> dict[str, Any]:
    """The calling key's tracks (without samples), oldest first."""
    total, items = storage_tracks.listing(store, current_owner.get() or "anonymous", offset, limit)
    return {"total": total, "offset": offset, "tracks": items}


@router.get("/{track_id}", responses=responses(404, 503))
def get_track(track_id: str, store: StoreDep, samples: bool = False,
              speed_kmh: Annotated[float | None, Query(gt=0, le=400)] = None) -> dict[str, Any]:
    """One track: length, step, cleaning, quality (``?samples=true`` adds the resampled x_m, zeta_mm;
    ``?speed_kmh=`` the UIC 518 class of each section at that speed and the worst, as ``verdict``)."""
    doc = storage_tracks.load(store, current_owner.get(), track_id)
    if doc is None:
        raise ProblemError(404, f"no track {track_id!r}")
    out = storage_tracks.public(doc, track_id)
    if speed_kmh is not None:
        out["verdict"] = verdict_at(doc["quality"], speed_kmh)
    return out | ({"track": doc["track"]} if samples else {})


@router.delete("/{track_id}", status_code=204, responses=responses(404, 409, 503))
def delete_track(track_id: str, store: StoreDep) -> Response:
    """Remove a track; refused (409) while a scenario that uses it is queued or running."""
    storage_tracks.delete(store, current_owner.get(), track_id)
    return Response(status_code=204)
