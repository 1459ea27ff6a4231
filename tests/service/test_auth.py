"""API keys (RAILDYN_API_KEYS): every endpoint but /health and the docs needs ``Authorization: Bearer <key>``
(401 problem with ``WWW-Authenticate: Bearer`` otherwise); the OpenAPI document declares the bearer
scheme; one key's unfinished work is capped (429 with Retry-After) without touching the others'."""

from __future__ import annotations

import re
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from service.config import Settings

from .test_errors import problem
from .utils import poll_status, short_scenario

# the fast loop (-m "not slow") leaves these out: per-key caps over real runs: about 12 s
pytestmark = pytest.mark.slow

KEYS = ("key-one-0123456789", "key-two-9876543210")
ID = "0123456789abcdef0123456789abcdef"
PUBLIC = {"/health", "/docs", "/redoc", "/openapi.json"}


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


@pytest.fixture
def keyed(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings.model_copy(update={"api_keys": ",".join(KEYS)}))) as c:
        yield c


def operations(c: TestClient) -> list[tuple[str, str]]:
    doc = c.get("/openapi.json").json()
    return [(m.upper(), re.sub(r"\{[^}]+\}", ID, p).replace("{fmt}", "png"))
            for p, item in doc["paths"].items() for m in item if m in ("get", "post", "put", "patch", "delete")]


def test_every_endpoint_but_health_and_docs_needs_a_key(keyed):
    ops = operations(keyed)
    assert len(ops) > 10
    for method, path in ops:
        if path in PUBLIC:
            continue
        for headers in ({}, bearer("wrong"), {"Authorization": f"Basic {KEYS[0]}"}):
            r = keyed.request(method, path, headers=headers, json={})
            p = problem(r, 401)
            assert r.headers["www-authenticate"].startswith("Bearer"), (method, path)
            assert "key" in p["detail"]
    for path in PUBLIC:
        assert keyed.get(path).status_code == 200, path


def test_a_valid_key_is_served_and_the_run_finishes(keyed, workers):
    workers.start(1)
    for key in KEYS:
        r = keyed.post("/scenarios", json=short_scenario(150 + len(key)), headers=bearer(key))
        assert r.status_code == 202, r.text
        state = poll_status(_Authed(keyed, key), f"/scenarios/{r.json()['id']}", 60)
        assert state["status"] == "finished", state


def test_no_keys_set_means_no_authentication(client):
    assert client.post("/scenarios", json=short_scenario()).status_code == 202


def test_openapi_declares_the_bearer_scheme(keyed):
    doc = keyed.get("/openapi.json").json()
    scheme = doc["components"]["securitySchemes"]["ApiKey"]
    assert (scheme["type"], scheme["scheme"]) == ("http", "bearer") and "RAILDYN_API_KEYS" in scheme["description"]
    for path, item in doc["paths"].items():
        for method, op in item.items():
            if path == "/health":
                assert "security" not in op
            else:  # what Swagger UI's Authorize button attaches the key to
                assert op["security"] == [{"ApiKey": []}], (method, path)
                assert "401" in op["responses"]


def test_unfinished_work_per_key_is_capped(settings, workers):
    cap = 3
    s = settings.model_copy(update={"api_keys": ",".join(KEYS), "max_queued_per_key": cap,
                                    "queue_full_retry_after_s": 7})
    with TestClient(create_app(s)) as c:
        one, two = bearer(KEYS[0]), bearer(KEYS[1])
        ids = [c.post("/scenarios", json=short_scenario(100 + i), headers=one).json()["id"] for i in range(cap)]
        r = c.post("/scenarios", json=short_scenario(190), headers=one)
        p = problem(r, 429)
        assert r.headers["retry-after"] == "7" and str(cap) in p["detail"]
        # a batch counts all its scenarios
        problem(c.post("/batches", json={"scenarios": [short_scenario(191), short_scenario(192)]}, headers=one), 429)
        # resubmitting what is already queued costs nothing; the other key is not affected
        assert c.post("/scenarios", json=short_scenario(100), headers=one).status_code == 202
        assert c.post("/scenarios", json=short_scenario(190), headers=two).status_code == 202
        workers.start(1)
        for sid in ids:
            assert poll_status(_Authed(c, KEYS[0]), f"/scenarios/{sid}", 60)["status"] == "finished"
        assert c.post("/scenarios", json=short_scenario(190.5), headers=one).status_code == 202


class _Authed:
    """``client.get`` with a key, for ``poll_status``."""

    def __init__(self, client: TestClient, key: str) -> None:
        self.client, self.key = client, key

    def get(self, path: str):
        return self.client.get(path, headers=bearer(self.key))


def test_compose_passes_the_keys_through():
    import yaml

    from .utils import ROOT

    services = yaml.safe_load((ROOT / "docker-compose.yml").read_text())["services"]
    for name in ("api", "worker"):
        assert services[name]["environment"]["RAILDYN_API_KEYS"] == "${RAILDYN_API_KEYS:-}", name
