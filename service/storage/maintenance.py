"""``Storage``'s retention and clean-up: time series dropped after their retention, blob folders no record
names and reports of batches that are gone."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import cast

from service.storage.base import StorageBase
from service.storage.records import token_age_s


class Maintenance(StorageBase):
    """Retention of time series and removal of orphaned blobs (the API's periodic sweep)."""

    def drop_timeseries(self, older_than_s: float, now: float | None = None, limit: int = 1000) -> int:
        """Remove the time series and figures of runs finished more than ``older_than_s`` ago, keeping
        their results, verdicts and PSDs; returns how many runs lost them."""
        now = time.time() if now is None else now
        # without withscores: a list of members (bytes, the client does not decode)
        members = cast("list[bytes]", self.redis.zrangebyscore(self.timeseries_key, "-inf", now - older_than_s,
                                                               start=0, num=limit))
        dropped = 0
        for m in members:
            kind, _, task_id = m.decode().partition(":")
            token = cast("bytes | None", self.redis.hget(self.key(kind, task_id), "blobs"))
            if token:
                folder = f"{kind}/{task_id}/{token.decode()}"
                self.blobs.delete(f"{folder}/timeseries")
                self.blobs.delete(f"{folder}/figures")
            dropped += self._dropped(keys=[self.key(kind, task_id), self.timeseries_key],
                                     args=[m, token or b"", repr(now)])
        return dropped

    def sweep_blobs(self, grace_s: float, kinds: tuple[str, ...] = ("scenario", "domain")) -> int:
        """Remove blob folders no record names (older than ``grace_s``, so a run between writing its
        blobs and finishing is never touched), reports of batches that are gone, and temporary files of
        interrupted writes; returns how many entries were removed."""
        now, removed = time.time(), 0
        for kind in kinds:
            ids = self.blobs.children(kind)
            for chunk in _chunks(ids, 500):
                pipe = self.redis.pipeline(transaction=False)
                for task_id in chunk:
                    pipe.hget(self.key(kind, task_id), "blobs")
                for task_id, current in zip(chunk, pipe.execute(), strict=True):
                    current = current.decode() if current else None
                    for token in self.blobs.children(f"{kind}/{task_id}"):
                        if token != current and token_age_s(token, now) > grace_s:
                            self.blobs.delete(f"{kind}/{task_id}/{token}")
                            removed += 1
                    self.blobs.prune(f"{kind}/{task_id}")
        for batch_id in self.blobs.children("batch"):
            if not self.redis.exists(self.batch_key(batch_id)):
                self.blobs.delete(f"batch/{batch_id}")
                removed += 1
        return removed + self.blobs.sweep_tmp(grace_s)


def _chunks(xs: list, n: int) -> Iterator[list]:
    for i in range(0, len(xs), n):
        yield xs[i:i + n]
