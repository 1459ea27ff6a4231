"""Fixtures of the service tests: a real Redis of the suite's own (a redis-server started on a free port
in a temporary directory, checked to be ours, flushed around each test), real ``python -m worker``
processes, the app in-process (TestClient) or served by uvicorn on loopback.
"""

from __future__ import annotations

import atexit
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app.main import create_app
from service.config import Settings
from tests.redis_server import RedisServer

from .utils import FAST, LiveServer, Workers

# started at import, not in a fixture: test_openapi builds its app at collection time
_SERVER = RedisServer()
_SERVER.start()
atexit.register(_SERVER.stop)
TEST_REDIS_URL = _SERVER.url


@pytest.fixture(scope="session")
def redis_url() -> str:
    conn = Redis.from_url(TEST_REDIS_URL, socket_connect_timeout=2)
    try:
        conn.ping()
    except Exception as e:  # the service tests need the real thing
        pytest.fail(f"the suite's own Redis at {TEST_REDIS_URL} does not answer ({e})")
    finally:
        conn.close()
    return TEST_REDIS_URL


@pytest.fixture
def redis(redis_url: str) -> Iterator[Redis]:
    conn = Redis.from_url(redis_url)
    conn.flushdb()
    yield conn
    conn.flushdb()
    conn.close()


@pytest.fixture
def settings(redis: Redis, redis_url: str, tmp_path) -> Settings:
    # each test its own blob directory, shared by its API and workers like the compose volume
    # a synchronous analysis' miss waits for its job up to sync_wait_s: a loaded CI machine took longer than
    # the default 10 s for a profile pair's sensitivities (the 503 itself is test_deferred's)
    return Settings(redis_url=redis_url, max_batch_size=100, blob_url=str(tmp_path / "blobs"), sync_wait_s=60,
                    **FAST)


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as c:
        yield c


#: two API keys of the tests that need keys set (owners, tracks, the results page)
KEY_A, KEY_B = "key-a-0123456789", "key-b-9876543210"


@pytest.fixture
def keyed_settings(settings: Settings) -> Settings:
    return settings.model_copy(update={"api_keys": f"{KEY_A},{KEY_B}"})


@pytest.fixture
def keyed(keyed_settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(keyed_settings)) as c:
        yield c


@pytest.fixture
def workers(settings: Settings) -> Iterator[Workers]:
    w = Workers(settings)
    yield w
    w.stop_all()


@pytest.fixture
def live_server(settings: Settings) -> Iterator[str]:
    server = LiveServer(settings)
    yield server.url
    server.stop()
