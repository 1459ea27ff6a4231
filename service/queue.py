"""The RQ queues the API enqueues on and the workers serve: one serializer for both sides (JSON, so a
job's arguments are plain data and never pickled)."""

from __future__ import annotations

from redis import Redis
from rq import Queue
from rq.serializers import JSONSerializer

#: Job function of each task kind, by import path (what RQ stores; never pickled).
JOB_FUNCTIONS = {"scenario": "worker.jobs.run_scenario", "domain": "worker.jobs.run_domain"}
CHUNK_FUNCTION = "worker.chunks.run_chunk"


def make_queue(redis: Redis, name: str) -> Queue:
    return Queue(name, connection=redis, serializer=JSONSerializer)
