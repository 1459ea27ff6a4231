"""``Storage``'s bulk side: results, the blobs of a run, batches and their reports, cached analyses."""

from __future__ import annotations

import json

from .storage_base import StorageBase
from .storage_records import Batch, Record


class ResultsAndBatches(StorageBase):
    """Results, the blobs of a run and batches: what the API reads back for its users."""

    def result(self, kind: str, task_id: str) -> dict | None:
        raw = self.redis.get(self.key(kind, task_id, "result"))
        return json.loads(raw) if raw is not None else None

    def results(self, kind: str, task_ids: list[str]) -> list[dict | None]:
        if not task_ids:
            return []
        raws = self.redis.mget([self.key(kind, i, "result") for i in task_ids])
        return [json.loads(r) if r is not None else None for r in raws]

    def timeseries_blob(self, rec: Record, model: str) -> bytes | None:
        """Compressed time series of one model's run (None: not run, or dropped by retention)."""
        return self.blobs.get(f"{rec.blob_folder}/timeseries/{model}.npz") if rec.blob_folder else None

    def psd(self, rec: Record) -> dict[str, dict]:
        """The PSDs of a finished scenario by model (empty when it has none)."""
        raw = self.blobs.get(f"{rec.blob_folder}/psd.json") if rec.blob_folder else None
        return json.loads(raw) if raw else {}

    def figure(self, rec: Record, name: str) -> bytes | None:
        return self.blobs.get(f"{rec.blob_folder}/figures/{name}") if rec.blob_folder else None

    def put_figure(self, rec: Record, name: str, data: bytes) -> None:
        """Cache a rendered figure in the record's blob folder, only while the record still names it."""
        if not rec.blob_folder:
            return
        key = f"{rec.blob_folder}/figures/{name}"
        self.blobs.put(key, data)
        if self.redis.hget(self.key(rec.kind, rec.id), "blobs") != (rec.blobs or "").encode():
            self.blobs.delete(key)  # deleted or re-run meanwhile: leave no orphan

    # ------------------------------------------------------------ batches

    def put_batch(self, batch: Batch) -> bool:
        """Store a batch unless one with its id exists; True where created."""
        return bool(self._create_batch(keys=[self.batch_key(batch.id), self.batch_key(batch.id, "ids")],
                                       args=[repr(batch.created_at), batch.title, *batch.scenario_ids]))

    def get_batch(self, batch_id: str) -> Batch | None:
        pipe = self.redis.pipeline(transaction=False)
        pipe.hgetall(self.batch_key(batch_id))
        pipe.lrange(self.batch_key(batch_id, "ids"), 0, -1)
        h, ids = pipe.execute()
        if not h:
            return None
        return Batch(id=batch_id, title=h.get(b"title", b"").decode(), created_at=float(h[b"created_at"]),
                     scenario_ids=[i.decode() for i in ids])

    def delete_batch(self, batch_id: str) -> bool:
        existed = bool(self.redis.delete(self.batch_key(batch_id), self.batch_key(batch_id, "ids")))
        self.blobs.delete(f"batch/{batch_id}")
        return existed

    def report(self, batch_id: str, digest: str) -> bytes | None:
        return self.blobs.get(f"batch/{batch_id}/report-{digest}.html")

    def put_report(self, batch_id: str, digest: str, html: bytes) -> None:
        """Keep a finished batch's report, only while the batch exists."""
        key = f"batch/{batch_id}/report-{digest}.html"
        self.blobs.put(key, html)
        if not self.redis.exists(self.batch_key(batch_id)):
            self.blobs.delete(f"batch/{batch_id}")

    # ------------------------------------------------------------ cache

    def cached(self, name: str, key: str) -> dict | None:
        raw = self.redis.get(self.cache_key(name, key))
        return json.loads(raw) if raw is not None else None

    def put_cached(self, name: str, key: str, value: dict) -> None:
        self.redis.set(self.cache_key(name, key), json.dumps(value))
