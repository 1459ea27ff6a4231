"""The API process's in-memory cache of terminal status documents (``Storage.doc_cache``)."""

from __future__ import annotations

from collections import OrderedDict


class DocCache:
    """Serialised status documents of finished and failed records in this API process's memory, least
    recently used first out beyond ``max_bytes``.

    Correct across processes because it is used only while subscribed to the invalidation channel
    (``Storage.follow_invalidations``), which every change of a terminal record is published on, and
    because a document read before an eviction is never inserted after it (``token``/``put``).
    """

    def __init__(self, max_bytes: int = 64 * 1024 * 1024) -> None:
        self.max_bytes = max_bytes
        self.live = False
        self._gen = 0
        self._docs: OrderedDict[str, bytes] = OrderedDict()
        self._bytes = 0

    def get(self, member: str) -> bytes | None:
        doc = self._docs.get(member) if self.live else None
        if doc is not None:
            self._docs.move_to_end(member)
        return doc

    def token(self) -> int:
        """Take before reading a document from Redis; hand to ``put``."""
        return self._gen

    def put(self, member: str, doc: bytes, token: int) -> None:
        if not self.live or token != self._gen or len(doc) > self.max_bytes:
            return  # an eviction (or a reconnect) came in between: the document may be stale
        old = self._docs.pop(member, None)
        self._bytes += len(doc) - (len(old) if old is not None else 0)
        self._docs[member] = doc
        while self._bytes > self.max_bytes:
            self._bytes -= len(self._docs.popitem(last=False)[1])

    def evict(self, member: str) -> None:
        self._gen += 1
        old = self._docs.pop(member, None)
        if old is not None:
            self._bytes -= len(old)

    def reset(self, live: bool) -> None:
        self._gen += 1
        self._docs.clear()
        self._bytes = 0
        self.live = live

    def __len__(self) -> int:
        return len(self._docs)
