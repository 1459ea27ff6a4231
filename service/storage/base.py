"""What every part of ``Storage`` stands on: the Redis connection, the blob store, the key names and the
registered write scripts."""

from __future__ import annotations

from redis import Redis

from service.storage import scripts as lua
from service.storage.blobs import BlobStore


class StorageBase:
    """The connection (``decode_responses=False``), the blob store (when not given, this deployment's
    namespace of ``RAILDYN_BLOB_URL``'s: ``service.deployment``)
    and the keys of ``service.storage``."""

    def __init__(self, redis: Redis, prefix: str = "raildyn", blobs: BlobStore | None = None) -> None:
        if blobs is None:
            from service.config import get_settings
            from service.deployment import DeploymentBlobs

            blobs = DeploymentBlobs(redis, prefix, get_settings().blob_url)
        self.redis = redis
        self.prefix = prefix
        self.blobs = blobs
        self._create_many = redis.register_script(lua.CREATE_MANY)
        self._claim = redis.register_script(lua.CLAIM)
        self._beat = redis.register_script(lua.BEAT)
        self._finish = redis.register_script(lua.FINISH)
        self._fail = redis.register_script(lua.FAIL)
        self._replace_job = redis.register_script(lua.REPLACE_JOB)
        self._create_batch = redis.register_script(lua.CREATE_BATCH)
        self._dropped = redis.register_script(lua.DROPPED)

    # ------------------------------------------------------------ keys

    def key(self, kind: str, task_id: str, part: str = "") -> str:
        return f"{self.prefix}:{kind}:{task_id}" + (f":{part}" if part else "")

    @property
    def pending_key(self) -> str:
        return f"{self.prefix}:pending"

    @property
    def timeseries_key(self) -> str:
        return f"{self.prefix}:timeseries"

    @property
    def invalidation_channel(self) -> str:
        """Pub/sub channel naming each record whose terminal status document changed or went."""
        return f"{self.prefix}:invalidate"

    def batch_key(self, batch_id: str, part: str = "") -> str:
        return f"{self.prefix}:batch:{batch_id}" + (f":{part}" if part else "")

    def cache_key(self, name: str, key: str) -> str:
        return f"{self.prefix}:cache:{name}:{key}"
