"""Per-client cap on unfinished work, so one API key cannot fill the queues and starve the others.

Each client (an API key, by a digest of it; ``anonymous`` when the server has no keys) has a set of the
tasks it submitted, ``P:owner:{owner}:tasks`` ("kind:id" like ``P:pending``). Before a submission, the
set is cut to the tasks still pending and the request is refused with 429 and ``Retry-After`` if those
plus the request's tasks not already pending would pass ``max_queued_per_key``. A task shared by two
clients counts for both. Concurrent submissions of one client may pass the cap by one request.

The owner of the current request is a context variable set by ``app.api.deps.require_key`` (an async
dependency, so the value reaches the route and ``TaskQueue.submit`` in the worker thread).
"""

from __future__ import annotations

from contextvars import ContextVar

from redis import Redis

from app.problems import ProblemError

#: Owner of the request being served; None outside a request (workers, scripts): no cap.
current_owner: ContextVar[str | None] = ContextVar("raildyn_owner", default=None)

# KEYS: owner set, pending set. ARGV: limit, then the request's members. Returns {allowed, unfinished}.
_RESERVE = """
if redis.call('EXISTS', KEYS[1]) == 1 then
  redis.call('SINTERSTORE', KEYS[1], KEYS[1], KEYS[2])
end
local n = redis.call('SCARD', KEYS[1])
local add = 0
for i = 2, #ARGV do
  if redis.call('SISMEMBER', KEYS[2], ARGV[i]) == 0 then add = add + 1 end
end
if n + add > tonumber(ARGV[1]) then return {0, n} end
return {1, n}
"""


class Quota:
    def __init__(self, redis: Redis, prefix: str, limit: int, retry_after_s: int) -> None:
        self.redis, self.prefix, self.limit, self.retry_after_s = redis, prefix, limit, retry_after_s
        self._reserve = redis.register_script(_RESERVE)

    def key(self, owner: str) -> str:
        return f"{self.prefix}:owner:{owner}:tasks"

    def check(self, owner: str, members: list[str]) -> None:
        """Raise a 429 problem if ``members`` would take ``owner`` past the cap."""
        allowed, unfinished = self._reserve(keys=[self.key(owner), f"{self.prefix}:pending"],
                                            args=[self.limit, *members])
        if not allowed:
            raise ProblemError(
                429, f"this API key has {unfinished} unfinished tasks; {len(members)} more would pass its "
                     f"limit of {self.limit} (RAILDYN_MAX_QUEUED_PER_KEY): retry once some have finished",
                headers={"Retry-After": str(self.retry_after_s)})

    def record(self, owner: str, members: list[str]) -> None:
        for i in range(0, len(members), 1000):
            self.redis.sadd(self.key(owner), *members[i:i + 1000])
