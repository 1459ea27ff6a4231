"""A deployment owns its blobs.

A *deployment* is one Redis (and key prefix) with the API processes and workers that use it. Several
deployments may point at one blob store (two clones on one machine share the default folder), and each
one's orphan sweep removes what its own Redis does not name; so each deployment keeps its blobs in a
namespace of its own, named by an identity kept in its Redis::

    P:deployment     string  JSON {"id", "namespace", "created_at"}, written once (SET NX) by the first
                             API or worker that opens the store

    deployments/{id}/...                          the deployment's blobs (``service.storage``'s keys below it)
    deployments/{id}/deployment.json              who owns the folder: id, prefix, Redis host, creation

A Redis whose records already named blob folders when it first met this code (an upgrade) keeps its
blobs where they are, at the top of the store (``namespace`` ""), and claims that place with
``.deployment-root`` (its id): a second such deployment on the same store is refused with a message
saying what to do, since its records' blobs there are mixed with the first one's. The sweep of a top-
level deployment lists only ``scenario/``, ``domain/`` and ``batch/``, never ``deployments/``.

The identity is read on first use of the store, not at import: the API starts (and answers 503) while
Redis is down, as before. A Redis that lost its data (no persistence) starts a new deployment; the old
namespace is then garbage nobody sweeps: its ``deployment.json`` names the Redis it belonged to.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
import uuid
from typing import IO, cast
from urllib.parse import urlparse

from redis import Redis

from service.storage.blobs import BlobStore, LocalBlobStore, open_blob_store

NAMESPACE_DIR = "deployments"
ROOT_CLAIM = ".deployment-root"
OWNER_FILE = "deployment.json"

log = logging.getLogger(__name__)


class DeploymentConflict(RuntimeError):
    """The blob store's place this deployment would use is claimed by another deployment."""


def identity_key(prefix: str) -> str:
    return f"{prefix}:deployment"


def _has_legacy_blobs(redis: Redis, prefix: str) -> bool:
    """Whether this Redis has records naming blobs written before deployments had identities: any record
    with a blob folder (``blobs``). Since then, a record gets one only after its writer has read (or made)
    the identity, so such records without an identity can only be older."""
    if redis.exists(f"{prefix}:timeseries"):  # finished runs with time series: the quick answer
        return True
    depth = prefix.count(":") + 2  # P:kind:id, not P:kind:id:result and the like
    for kind in ("scenario", "domain"):
        keys = [k for k in redis.scan_iter(match=f"{prefix}:{kind}:*", count=1000) if k.count(b":") == depth]
        for i in range(0, len(keys), 500):
            pipe = redis.pipeline(transaction=False)
            for k in keys[i:i + 500]:
                pipe.hexists(k, "blobs")
            if any(pipe.execute()):
                return True
    return False


def deployment_identity(redis: Redis, prefix: str) -> dict:
    """This deployment's identity, created on first call (by whichever process comes first)."""
    key = identity_key(prefix)
    raw = redis.get(key)
    if raw is None:
        new_id = uuid.uuid4().hex
        namespace = "" if _has_legacy_blobs(redis, prefix) else f"{NAMESPACE_DIR}/{new_id}"
        doc = json.dumps({"id": new_id, "namespace": namespace, "created_at": time.time()})
        redis.set(key, doc, nx=True)  # a racing process may have won: read whichever is stored
        raw = redis.get(key)
        if raw is None:
            raise RuntimeError(f"{key} vanished right after it was written")
    return cast(dict, json.loads(raw))


def _join(url: str, namespace: str) -> str:
    if not namespace:
        return url
    parsed = urlparse(url)
    if parsed.scheme in ("", "file"):
        return os.path.join(parsed.path if parsed.scheme else url, *namespace.split("/"))
    return url.rstrip("/") + "/" + namespace


def _redis_name(redis: Redis) -> str:
    """Host, port and db of the connection, never its credentials."""
    kw = redis.connection_pool.connection_kwargs
    where = kw.get("path") or f"{kw.get('host', '?')}:{kw.get('port', '?')}"
    return f"{where}/{kw.get('db', 0)}"


def _claim_root(top: BlobStore, ident: str) -> None:
    """Claim the top of the store for a deployment from before namespaces, or refuse if another has."""
    data = ident.encode()
    if isinstance(top, LocalBlobStore):
        path = top.root / ROOT_CLAIM
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)  # atomic: one claimant wins
            with os.fdopen(fd, "wb") as f:
                f.write(data)
        except FileExistsError:
            pass
    elif top.get(ROOT_CLAIM) is None:
        top.put(ROOT_CLAIM, data)
    holder = (top.get(ROOT_CLAIM) or b"").decode().strip()
    if holder != ident:
        raise DeploymentConflict(
            f"the blob store {top.url} holds the blobs of deployment {holder} at its top level, and this "
            f"deployment ({ident}) has records from before deployments kept their blobs apart, which point "
            "there too: starting would let each one's orphan sweep delete the other's time series. Give this "
            "deployment a blob store of its own (RAILDYN_BLOB_URL) and re-run the scenarios whose data it "
            f"needs, or remove {ROOT_CLAIM} from the store if deployment {holder} is gone for good.")


def open_deployment_store(redis: Redis, prefix: str, url: str) -> BlobStore:
    """The blob store of the deployment that ``redis`` and ``prefix`` name, inside the store at ``url``."""
    ident = deployment_identity(redis, prefix)
    namespace = ident["namespace"]
    if not namespace:
        top = open_blob_store(url)
        _claim_root(top, ident["id"])
        return top
    store = open_blob_store(_join(url, namespace))
    try:  # a label for whoever finds the folder: a store refusing writes now must not stop the service
        if store.get(OWNER_FILE) is None:
            store.put(OWNER_FILE, json.dumps({"id": ident["id"], "prefix": prefix, "redis": _redis_name(redis),
                                              "created_at": ident["created_at"]}).encode())
    except OSError as e:
        log.warning("blob store %s: could not write %s (%s); the next process tries again", store.url, OWNER_FILE, e)
    return store


class DeploymentBlobs:
    """The deployment's blob store, resolved on first use (so a process starts while Redis is down):
    every ``BlobStore`` call goes to ``open_deployment_store``'s store once Redis has answered.

    The identity is read again at most every ``RECHECK_S``: a Redis emptied under a running service
    (FLUSHDB) gets this process's identity back (SET NX), and a process that finds another one stored
    follows it, so the API and the workers keep writing and reading one namespace."""

    RECHECK_S = 2.0

    def __init__(self, redis: Redis, prefix: str, url: str) -> None:
        self._redis, self._prefix, self._url = redis, prefix, url
        self._store: BlobStore | None = None
        self._doc: bytes | None = None
        self._checked = 0.0
        self._lock = threading.Lock()

    def resolve(self) -> BlobStore:
        """The namespaced store (reads the identity from Redis the first time; RedisError while down)."""
        if self._store is not None and time.monotonic() - self._checked < self.RECHECK_S:
            return self._store
        with self._lock:
            key = identity_key(self._prefix)
            raw = cast("bytes | None", self._redis.get(key))
            if raw is None and self._doc is not None:
                self._redis.set(key, self._doc, nx=True)
                raw = cast("bytes | None", self._redis.get(key))
            if self._store is None or raw != self._doc:
                self._store = open_deployment_store(self._redis, self._prefix, self._url)
                self._doc = cast("bytes | None", self._redis.get(key))
            self._checked = time.monotonic()
            return self._store

    @property
    def url(self) -> str:
        return self.resolve().url

    def put(self, key: str, data: bytes) -> None:
        self.resolve().put(key, data)

    def get(self, key: str) -> bytes | None:
        return self.resolve().get(key)

    def open(self, key: str) -> IO[bytes] | None:
        return self.resolve().open(key)

    def local_path(self, key: str) -> str | None:
        return self.resolve().local_path(key)

    def delete(self, prefix: str) -> None:
        self.resolve().delete(prefix)

    def children(self, prefix: str) -> list[str]:
        return self.resolve().children(prefix)

    def prune(self, prefix: str) -> None:
        self.resolve().prune(prefix)

    def size(self, prefix: str = "") -> int:
        return self.resolve().size(prefix)

    def sweep_tmp(self, older_than_s: float) -> int:
        return self.resolve().sweep_tmp(older_than_s)
