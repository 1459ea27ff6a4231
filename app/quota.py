"""Per-key cap on unfinished work, so one API key cannot fill the queues and starve the others.

Each owner (an API key's name, ``app.api.deps.owner_of``; ``anonymous`` when the server has no keys) holds
a reservation, ``P:owner:{owner}:reserved`` (zset of "kind:id"), for every task it submitted that has
not finished or failed. A submission is checked and reserved in one Lua script (``lua.RESERVE``):

- each distinct task of the request costs one reservation (a batch of 10 scenarios costs 10), unless the
  owner holds one for it already (resubmitting what is queued costs nothing) or it is finished (shared,
  nothing runs); a task shared by two owners costs each of them one;
- the request is refused whole, 429 with ``Retry-After``, if the owner's reservations plus its cost would
  pass ``max_queued_per_key``; otherwise all its reservations are taken in the same step.

Because check and reservation are one atomic step, the guarantee is exact: an owner's reservations never
exceed the cap, whatever the number of concurrent submissions, and every unfinished task it submitted
holds one. A reservation is released when its task finishes or fails (``lua.FINISH`` / ``lua.FAIL``, for
every owner of the record) or when the owner deletes the task; one whose record vanished otherwise (an
API killed between reserving and creating, a Redis restore) is dropped the next time the owner is at the
cap, once older than ``RESERVATION_GRACE_S``.

The owner of the current request is a context variable set by ``app.api.deps.require_key`` (an async
dependency, so the value reaches the route and ``TaskQueue.submit`` in the worker thread).
"""

from __future__ import annotations

import time
from contextvars import ContextVar
from typing import cast

from redis import Redis

from service.problems import ProblemError
from service.storage import scripts as lua

#: Owner of the request being served; None outside a request (workers, scripts): no cap, no owner.
current_owner: ContextVar[str | None] = ContextVar("raildyn_owner", default=None)

#: A reservation whose record does not exist is kept this long, s: the record is created right after it
#: is reserved (one round trip), so only a reservation whose record was never made or was lost gets older.
RESERVATION_GRACE_S = 60.0


class Quota:
    def __init__(self, redis: Redis, prefix: str, limit: int, retry_after_s: int,
                 steps_limit: int = 10**12) -> None:
        self.redis, self.prefix, self.limit, self.retry_after_s = redis, prefix, limit, retry_after_s
        self.steps_limit = steps_limit
        self._reserve = redis.register_script(lua.RESERVE)

    def key(self, owner: str) -> str:
        return f"{self.prefix}:owner:{owner}:reserved"

    def work_key(self, owner: str) -> str:
        return f"{self.prefix}:owner:{owner}:work"

    def reserve(self, owner: str, members: list[str], steps: dict[str, int] | None = None) -> list[str]:
        """Check and take ``owner``'s reservations for ``members`` ("kind:id", distinct) in one step and
        claim them for the owner; raise a 429 problem (taking nothing) if they would pass the cap in tasks
        or, with ``steps`` (planned integration steps by member; 0 where absent), in planned work.
        Returns the members newly reserved (for ``release`` should creating them fail)."""
        planned = steps or {}
        pairs = [x for m in members for x in (m, int(planned.get(m, 0)))]
        reply = cast("list", self._reserve(keys=[self.key(owner), self.work_key(owner)],
                                           args=[self.prefix, owner, self.limit, repr(time.time()),
                                                 RESERVATION_GRACE_S, self.steps_limit, *pairs]))
        allowed, unfinished, work = int(reply[0]), int(reply[1]), int(reply[2])
        if not allowed:
            asked = sum(int(planned.get(m, 0)) for m in members)
            raise ProblemError(
                429, f"this API key has {unfinished} unfinished scenarios or analyses planning {work} "
                     f"integration steps; this request's {len(members)} ({asked} steps) would pass its limit of "
                     f"{self.limit} tasks (RAILDYN_MAX_QUEUED_PER_KEY) or {self.steps_limit} steps "
                     "(RAILDYN_MAX_QUEUED_STEPS_PER_KEY): retry once some have finished",
                headers={"Retry-After": str(self.retry_after_s)})
        return [m.decode() if isinstance(m, bytes) else str(m) for m in reply[3:]]

    def release(self, owner: str, members: list[str]) -> None:
        """Give reservations back (a submission that failed after reserving)."""
        for i in range(0, len(members), 1000):
            self.redis.zrem(self.key(owner), *members[i:i + 1000])

    def held_steps(self, owner: str) -> int:
        """The planned integration steps of the owner's reserved tasks now."""
        work = {k.decode(): int(v) for k, v in cast("dict", self.redis.hgetall(self.work_key(owner))).items()}
        scores = cast("list", self.redis.zmscore(self.key(owner), list(work))) if work else []
        return sum(v for v, held in zip(work.values(), scores, strict=True) if held is not None)

    def held(self, owner: str) -> int:
        """The owner's reservations now (each an unfinished task it submitted)."""
        return int(self.redis.zcard(self.key(owner)))
