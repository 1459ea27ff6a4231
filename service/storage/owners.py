"""``Storage``'s owners: who may see and delete each scenario, batch and analysis.

Deduplication inside the computation, ownership outside it. A task's record, result and blobs are the
computation, keyed by the request's fingerprint and shared by everyone who submitted that request; the
set ``P:{kind}:{id}:owners`` names the owners (``app.api.deps.owner_of``: a digest of the key, never the
key) that submitted it, and ``P:owner:{owner}:index:{kind}`` lists an owner's objects for listing. An
owner sees an object only while it is in its owners set; a DELETE takes the caller out of the set and
removes the computation (record, result, blobs, job) only when no owner is left.

Records made before owners existed have no owners set: they stay visible to every caller, as they were
(their ids remain valid URLs). ``owner=None`` (workers, scripts, no request) sees everything.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, cast

from service.storage import scripts as lua
from service.storage.base import StorageBase

if TYPE_CHECKING:
    from redis import Redis
    from redis.asyncio import Redis as AsyncRedis


class OwnerCache:
    """Which owners this API process has seen own which records, so a status poll served from the document
    cache needs no Redis round trip to check its caller. Only "is an owner" is kept (never "is not", never
    "from before owners"): gaining an owner cannot make a fact wrong, losing one is published on the
    invalidation channel (``Owners.disown``, ``Storage.delete``), which evicts the record's facts. Used
    only while subscribed to that channel, like ``DocCache``, and a fact read before an eviction is never
    inserted after it (``token``/``put``)."""

    def __init__(self, max_entries: int = 200_000) -> None:
        self.max_entries = max_entries
        self.live = False
        self._gen = 0
        self._facts: dict[str, set[str]] = {}
        self._n = 0

    def get(self, member: str, owner: str) -> bool:
        return self.live and owner in self._facts.get(member, ())

    def token(self) -> int:
        return self._gen

    def put(self, member: str, owner: str, token: int) -> None:
        if not self.live or token != self._gen:
            return
        if self._n >= self.max_entries:  # a bound, not an LRU: facts are cheap to read again
            self._facts.clear()
            self._n = 0
        owners = self._facts.setdefault(member, set())
        if owner not in owners:
            owners.add(owner)
            self._n += 1

    def evict(self, member: str) -> None:
        self._gen += 1
        self._n -= len(self._facts.pop(member, ()))

    def reset(self, live: bool) -> None:
        self._gen += 1
        self._facts.clear()
        self._n = 0
        self.live = live


class Owners(StorageBase):
    """Ownership of records and batches (see the module docstring)."""

    def __init__(self, redis: Redis, *args, **kwargs) -> None:
        super().__init__(redis, *args, **kwargs)
        self.owner_cache = OwnerCache()
        self._claim_owner = redis.register_script(lua.CLAIM_OWNER)
        self._disown = redis.register_script(lua.DISOWN)
        self._bury = redis.register_script(lua.BURY)

    def owners_key(self, kind: str, object_id: str) -> str:
        return self.key(kind, object_id, "owners")  # for kind "batch" also batch_key(id, "owners")

    def index_key(self, owner: str, kind: str) -> str:
        return f"{self.prefix}:owner:{owner}:index:{kind}"

    def reserved_key(self, owner: str) -> str:
        return f"{self.prefix}:owner:{owner}:reserved"

    # ------------------------------------------------------------ reads

    def owns(self, owner: str | None, kind: str, object_id: str) -> bool:
        """May ``owner`` see the object? (True also for an object that does not exist but has no owners:
        the caller's own lookup then answers 404.)"""
        if owner is None:
            return True
        pipe = self.redis.pipeline(transaction=False)
        pipe.sismember(self.owners_key(kind, object_id), owner)
        pipe.exists(self.owners_key(kind, object_id))
        member, has_owners = pipe.execute()
        return bool(member) or not has_owners

    async def owns_async(self, aredis: AsyncRedis, owner: str | None, kind: str, object_id: str) -> bool:
        """``owns`` on the API's asyncio client (the status poll's path), through ``owner_cache``."""
        if owner is None:
            return True
        member = f"{kind}:{object_id}"
        if self.owner_cache.get(member, owner):
            return True
        token = self.owner_cache.token()
        async with aredis.pipeline(transaction=False) as pipe:
            pipe.sismember(self.owners_key(kind, object_id), owner)
            pipe.exists(self.owners_key(kind, object_id))
            is_owner, has_owners = await pipe.execute()
        if is_owner:
            self.owner_cache.put(member, owner, token)
        return bool(is_owner) or not has_owners

    def owned(self, owner: str, kind: str, offset: int = 0, limit: int = 100) -> tuple[int, list[str]]:
        """How many objects of ``kind`` the owner holds, and the ids of one page of them, oldest first."""
        pipe = self.redis.pipeline(transaction=False)
        pipe.zcard(self.index_key(owner, kind))
        pipe.zrange(self.index_key(owner, kind), offset, offset + limit - 1)
        total, members = pipe.execute()
        return int(total), [cast("bytes", m).decode().partition(":")[2] for m in members]

    # ------------------------------------------------------------ writes

    def claim_owner(self, owner: str, kind: str, object_id: str) -> None:
        """Make ``owner`` an owner of an object that takes no reservation (a batch). Claimed before the
        object is stored, so no new object is ever without owners."""
        self._claim_owner(keys=[self.owners_key(kind, object_id), self.index_key(owner, kind)],
                          args=[owner, f"{kind}:{object_id}", repr(time.time())])

    def disown(self, owner: str, kind: str, object_id: str) -> int:
        """Take ``owner``'s claim on an object away. Returns ``lua.DISOWN``'s answer: -1 no owners set (an
        object from before owners), 0 not an owner, 1 others still own it, 2 it was the last owner (the
        caller deletes the object, then calls ``bury``)."""
        member = f"{kind}:{object_id}"
        left = int(self._disown(keys=[self.owners_key(kind, object_id), self.index_key(owner, kind),
                                      self.reserved_key(owner)],
                                args=[owner, member, lua.TOMBSTONE]))
        if left > 0:  # every API process forgets that this owner owned it (and this one at once)
            self.redis.publish(self.invalidation_channel, member)
            self.owner_cache.evict(member)
        return left

    def bury(self, kind: str, object_id: str) -> None:
        """Remove the owners set of a deleted object (after ``disown`` answered 2)."""
        self._bury(keys=[self.owners_key(kind, object_id)], args=[lua.TOMBSTONE])
