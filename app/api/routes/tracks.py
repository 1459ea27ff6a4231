"""Stored track recordings: ``POST /tracks`` (CSV text with its column mapping), listing, GET, DELETE.
Parsing and cleaning: ``raildyn_core.track.recording``; storage and admission: ``service.storage.tracks``."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Query, Response, UploadFile
from pydantic import ConfigDict, field_validator, model_validator

from app.api.deps import StoreDep
from app.api.listing import DEFAULT_LIMIT, LimitQuery, OffsetQuery
from app.problems import responses
from app.quota import current_owner
from raildyn_core.track import recording
from raildyn_core.track.recording import (
    RecordingColumns,
    RecordingError,
    RecordingMapping,
    check_size,
    import_recording,
    verdict_at,
)
from service.problems import FieldError, ProblemError
from service.storage import tracks as storage_tracks

router = APIRouter(prefix="/tracks", tags=["tracks"])
#: The file upload has a path of its own: /tracks/file would also match /tracks/{track_id} (GET, DELETE),
#: whose methods a 405 on it would then advertise.
file_router = APIRouter(prefix="/track-files", tags=["tracks"])


class UploadForm(RecordingColumns):
    """The mapping as form fields. FastAPI hands a form model every field of the form, the file too:
    extra fields are let in here and refused by name in the route, all but ``file``."""

    model_config = ConfigDict(extra="allow")

    @model_validator(mode="before")
    @classmethod
    def _empty_is_absent(cls, data: Any) -> Any:
        # a form sends the fields left empty as "": those are not given (their defaults hold)
        if isinstance(data, dict):
            return {k: v for k, v in data.items() if v != "" and v != [""]}
        return data

    @field_validator("alignment_columns", mode="before")
    @classmethod
    def _comma_separated(cls, v: Any) -> Any:
        # Swagger UI sends a form's array as one comma-separated value; curl -F repeats the field
        if isinstance(v, list) and len(v) == 1 and isinstance(v[0], str) and "," in v[0]:
            return [c.strip() for c in v[0].split(",")]
        return v


def _refusal(e: RecordingError) -> ProblemError:
    if e.too_large:
        return ProblemError(413, str(e))
    field = "csv" if e.row is not None or e.field is None else e.field
    msg = str(e)
    return ProblemError(422, msg, [FieldError(field=field, message=msg, type="value_error")])


def _accept(body: RecordingMapping, response: Response, store: StoreDep) -> dict[str, Any]:
    try:
        doc = import_recording(body)
    except RecordingError as e:
        raise _refusal(e) from None
    owner = current_owner.get() or "anonymous"
    tid, created = storage_tracks.store_track(store, owner, doc)
    response.headers["Location"] = f"/tracks/{tid}"
    return storage_tracks.public(doc, tid) | {"deduplicated": not created}


@router.post("", status_code=201, responses=responses(413, 422, 503))
def upload_track(body: RecordingMapping, response: Response, store: StoreDep) -> dict[str, Any]:
    """Parse, clean and store a recording; 201 with its id, length, step, what the cleaning did and
    the quality per 200 m section. The same parsed track uploaded again by the same key is the same
    track. Nothing is stored when the upload is refused (422 naming row and column; 413 beyond the
    size limit, ``raildyn_core.track.recording.MAX_CSV_BYTES``). The same as a file: POST /track-files."""
    return _accept(body, response, store)


@file_router.post("", status_code=201, responses=responses(413, 422, 503))
def upload_track_file(file: Annotated[UploadFile, File(description="the recording: CSV text, UTF-8")],
                      mapping: Annotated[UploadForm, Form()], response: Response,
                      store: StoreDep) -> dict[str, Any]:
    """POST /tracks with the recording as a file (multipart/form-data: Swagger UI offers a file picker)
    and the mapping as form fields; the same answer, refusals and storage."""
    unknown = sorted(set(mapping.model_extra or {}) - {"file"})
    if unknown:
        raise _refusal(RecordingError("not a field of the mapping", field=unknown[0]))
    data = file.file.read(recording.MAX_CSV_BYTES + 1)  # read at call time: a test lowers it
    try:
        check_size(len(data))
        text = data.decode("utf-8-sig")  # a spreadsheet's byte-order mark is not part of the header
    except RecordingError as e:
        raise _refusal(e) from None
    except UnicodeDecodeError as e:
        raise _refusal(RecordingError(f"not UTF-8 text (byte {e.start}): save the file as UTF-8 CSV",
                                      field="file")) from None
    fields = mapping.model_dump(include=set(RecordingColumns.model_fields))
    return _accept(RecordingMapping(csv=text, **fields), response, store)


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
