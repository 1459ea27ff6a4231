"""Stored track recordings (``POST /tracks``) and the scenarios that use them.

A track is stored once per owner: its id is the fingerprint of the owner and the parsed samples, so the
same recording uploaded twice by one key is one track, and two keys hold separate records (each sees
only its own: ``Owners`` of kind "track"). Keys:

- ``P:track:{id}``: the import document (``raildyn_core.track.recording.import_recording``) as JSON,
  samples included;
- ``P:track:{id}:owners`` and the owner's index (``Owners.claim_owner``): listing and access;
- ``P:track:{id}:users``: ids of the scenarios admitted with ``{"type": "measured", "track_id": id}``;
  ``DELETE`` is refused (409) while one of them is queued or running.

Admission (``resolve``) validates a scenario with the stored samples put in (the run's length, its work,
its id: the same scenario, id and result as the track inline), but the record keeps the scenario as
submitted, ``{"type": "measured", "track_id": ...}`` (``by_reference``): a few hundred bytes instead of
the samples (a 3 km track's are about 165 kB), in every scenario of a sweep. The worker reads the
samples from ``P:track:{id}`` when it runs (``stored_track``); the result echoes the reference too.
A track cannot go while a scenario that uses it is queued or running (DELETE 409); a resubmission that
runs a scenario again writes its own reference into the record first (``TaskQueue.submit``).
"""

from __future__ import annotations

import json
from dataclasses import replace
from typing import TYPE_CHECKING

from pydantic import ValidationError

from raildyn_core.schema.scenario import MeasuredTrack, Scenario, fingerprint
from service.problems import ProblemError, unprocessable
from service.storage.records import TERMINAL, NewTask

if TYPE_CHECKING:
    from service.storage import Storage

KIND = "track"


def track_id_for(owner: str, doc: dict) -> str:
    return fingerprint([owner, doc["track"]["x_m"], doc["track"]["zeta_mm"]])


def public(doc: dict, track_id: str) -> dict:
    """The document without its samples (GET, the 201 answer): id, length, step, cleaning, quality."""
    return {"id": track_id} | {k: v for k, v in doc.items() if k != "track"}


def store_track(store: Storage, owner: str, doc: dict) -> tuple[str, bool]:
    """(id, created). Owner claimed before the record exists, as batches: never a track without owners."""
    tid = track_id_for(owner, doc)
    store.claim_owner(owner, KIND, tid)
    created = bool(store.redis.set(store.key(KIND, tid), json.dumps(doc), nx=True))
    return tid, created


def load(store: Storage, owner: str | None, track_id: str) -> dict | None:
    if not store.owns(owner, KIND, track_id):
        return None
    raw = store.redis.get(store.key(KIND, track_id))
    return json.loads(raw) if raw else None


def stored_track(store: Storage, track_id: str) -> dict | None:
    """The stored samples ``{"type": "measured", "x_m", "zeta_mm"}`` of a track, whoever owns it (the
    worker's read: the owner was checked at admission); None when the track is gone."""
    raw = store.redis.get(store.key(KIND, track_id))
    return json.loads(raw)["track"] if raw else None


def by_reference(tasks: list[NewTask], originals: list[Scenario], used: dict[str, list[int]]) -> list[NewTask]:
    """The tasks with each by-id scenario's record request its submitted form (the reference), not the
    resolved samples; ids, time-outs and planned work stay those of the resolved scenario."""
    out = list(tasks)
    for idx in used.values():
        for i in idx:
            out[i] = replace(out[i], request=originals[i].canonical_json())
    return out


def listing(store: Storage, owner: str, offset: int, limit: int) -> tuple[int, list[dict]]:
    total, ids = store.owned(owner, KIND, offset, limit)
    out = []
    for tid in ids:
        doc = load(store, owner, tid)
        if doc is not None:
            out.append(public(doc, tid))
    return total, out


def resolve(store: Storage, owner: str | None, scenarios: list[Scenario], listed: bool = True) -> dict[str, list[int]]:
    """Replace every ``track_id`` by the stored samples, in place; {track id: indices of its scenarios}.
    An unknown id (or another key's) is a 422 naming the scenario's field."""
    cache: dict[str, dict] = {}
    used: dict[str, list[int]] = {}
    for i, sc in enumerate(scenarios):
        t = sc.track
        if not isinstance(t, MeasuredTrack) or t.track_id is None:
            continue
        tid = t.track_id
        if tid not in cache:
            doc = load(store, owner, tid)
            if doc is None:
                where = f"scenarios.{i}.track.track_id" if listed else "track.track_id"
                raise unprocessable(where, f"no stored track {tid!r} (POST /tracks; tracks are per API key)")
            cache[tid] = doc["track"]
        # validated again whole: the run's length and sample budget depend on the track's length
        try:
            scenarios[i] = Scenario.model_validate(sc.model_dump(mode="json") | {"track": cache[tid]})
        except ValidationError as e:
            where = f"scenarios.{i}." if listed else ""
            err = e.errors()[0]
            field = where + ".".join(str(p) for p in err["loc"])
            raise unprocessable(field or where + "track", f"with stored track {tid!r}: {err['msg']}") from None
        used.setdefault(tid, []).append(i)
    return used


def record_users(store: Storage, used: dict[str, list[int]], scenario_ids: list[str]) -> None:
    if not used:
        return
    pipe = store.redis.pipeline(transaction=False)
    for tid, idx in used.items():
        pipe.sadd(store.key(KIND, tid, "users"), *{scenario_ids[i] for i in idx})
    pipe.execute()


def delete(store: Storage, owner: str | None, track_id: str) -> None:
    """404 if the caller has no such track, 409 while a scenario using it is queued or running."""
    if load(store, owner, track_id) is None:
        raise ProblemError(404, f"no track {track_id!r}")
    members = store.redis.smembers(store.key(KIND, track_id, "users"))
    users = [m.decode() if isinstance(m, bytes) else m for m in members]
    busy = [r.id for r in store.get_many("scenario", users, light=True) if r is not None and r.status not in TERMINAL]
    if busy:
        raise ProblemError(409, f"track {track_id!r} is used by {len(busy)} queued or running scenario(s), "
                                f"e.g. {busy[0]}: delete it when they have finished")
    if owner is not None and store.disown(owner, KIND, track_id) == 2:
        store.bury(KIND, track_id)
    store.redis.delete(store.key(KIND, track_id), store.key(KIND, track_id, "users"))
