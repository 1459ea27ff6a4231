"""Redis that asks for credentials and speaks TLS: one redis-server of this module's own with a
``requirepass`` (the default user), an ACL user limited to the service's keys and channels, and a TLS
port with a certificate the module makes with ``openssl``. The API, a worker, ``/health`` and
``/metrics`` work over each; a wrong password or an untrusted certificate is a start-up error that names
the URL without its secret; no secret reaches a log, a problem document or ``/health``."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from redis import Redis

from app.main import create_app
from service.config import Settings
from service.redis_url import RedisConfigError, redact
from tests.redis_server import RedisServer, free_port

from .utils import FAST, ROOT, Workers, poll_status, service_env, short_scenario, wait_until

pytestmark = pytest.mark.slow  # a redis-server, workers and runs: about 20 s

PASSWORD = "dflt-Secret-7Kq2"  # the default user's requirepass
USER, USER_PASSWORD = "raildyn", "acl-Secret-9Wm4"
WRONG = "wrong-Secret-3Jd8"
SECRETS = (PASSWORD, USER_PASSWORD, WRONG)
# what the service needs and no more: its own keys and RQ's, their channels, no admin commands
ACL = [USER, "on", f">{USER_PASSWORD}", "~raildyn:*", "~rq:*", "&raildyn:*", "&rq:*", "+@all", "-@admin",
       "-@dangerous", "+info"]


def _certificate(d: Path) -> tuple[Path, Path]:
    key, cert = d / "redis.key", d / "redis.crt"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out",
                    str(cert), "-days", "1", "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"],
                   check=True, capture_output=True)
    return key, cert


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Iterator[tuple[RedisServer, int, Path]]:
    d = tmp_path_factory.mktemp("tls")
    key, cert = _certificate(d)
    tls_port = free_port()
    srv = RedisServer(password=PASSWORD, extra=(
        "--user", *ACL, "--tls-port", str(tls_port), "--tls-cert-file", str(cert), "--tls-key-file", str(key),
        "--tls-ca-cert-file", str(cert), "--tls-auth-clients", "no"))
    srv.start()
    yield srv, tls_port, cert
    srv.stop()


def _urls(server) -> dict[str, str]:
    srv, tls_port, cert = server
    return {"acl user": f"redis://{USER}:{USER_PASSWORD}@127.0.0.1:{srv.port}/0",
            "tls": f"rediss://:{PASSWORD}@127.0.0.1:{tls_port}/0?ssl_ca_certs={cert}"}


def _settings(url: str, tmp_path: Path) -> Settings:
    return Settings(redis_url=url, blob_url=str(tmp_path / "blobs"), **FAST)


def _no_secret(*texts: str) -> None:
    for text in texts:
        for secret in SECRETS:
            assert secret not in text


def test_redact_hides_the_password_and_keeps_the_rest():
    assert redact("redis://u:pw@h:6379/0") == "redis://u:***@h:6379/0"
    assert redact("rediss://:pw@h:6380/1?ssl_ca_certs=/c.pem") == "rediss://:***@h:6380/1?ssl_ca_certs=/c.pem"
    assert redact("redis://h:6379/0?password=pw") == "redis://h:6379/0?password=***"
    assert redact("redis://localhost:6379/0") == "redis://localhost:6379/0"


@pytest.mark.parametrize("how", ["acl user", "tls"])
def test_api_worker_health_and_metrics_over_credentials(server, how, tmp_path, caplog):
    url = _urls(server)[how]
    s = _settings(url, tmp_path)
    conn = Redis(port=server[0].port, password=PASSWORD)  # the admin's: the ACL user may not flush
    conn.flushdb()
    log = tmp_path / "worker.log"
    with log.open("w") as out:
        worker = subprocess.Popen([sys.executable, "-m", "worker", "--log-level", "INFO"], cwd=ROOT,
                                  env=service_env(s), stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        caplog.set_level("INFO")
        with TestClient(create_app(s)) as c:
            sid = c.post("/scenarios", json=short_scenario()).json()["id"]
            assert poll_status(c, f"/scenarios/{sid}", 120)["status"] == "finished"
            assert c.get(f"/scenarios/{sid}/timeseries", params={"model": "linear"}).status_code == 200
            health = wait_until(lambda: (lambda r: r if r.json().get("workers") == 1 else None)(c.get("/health")),
                                30, what="the worker counted by /health")
            assert health.status_code == 200 and health.json()["redis"] == "ok"
            metrics = c.get("/metrics").text
            assert "raildyn_redis_up 1.0" in metrics and 'raildyn_jobs_finished_total{kind="scenario"} 1.0' in metrics
            _no_secret(health.text, metrics)
    finally:
        Workers.kill(worker)
        conn.flushdb()
        conn.close()
    _no_secret(log.read_text(), caplog.text)


@pytest.mark.parametrize("how", ["acl user", "tls"])
def test_a_wrong_password_is_a_start_up_error_naming_the_url_without_it(server, how, tmp_path):
    good = _urls(server)[how]
    bad = good.replace(USER_PASSWORD, WRONG).replace(PASSWORD, WRONG)
    where = redact(bad).split("?")[0]
    with pytest.raises(RedisConfigError) as e, TestClient(create_app(_settings(bad, tmp_path))):
        pass
    assert where in str(e.value) and "refused the credentials" in str(e.value)
    _no_secret(str(e.value))
    p = subprocess.run([sys.executable, "-m", "worker", "--no-warmup"], cwd=ROOT, env=service_env(
        _settings(bad, tmp_path)), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert where in p.stderr and "refused the credentials" in p.stderr
    _no_secret(p.stdout, p.stderr)


def test_an_untrusted_certificate_is_a_start_up_error(server, tmp_path):
    url = _urls(server)["tls"].split("?")[0]  # no ssl_ca_certs: the system's CAs do not know the test's
    with pytest.raises(RedisConfigError) as e, TestClient(create_app(_settings(url, tmp_path))):
        pass
    assert "TLS to Redis at" in str(e.value) and "certificate verify failed" in str(e.value)
    _no_secret(str(e.value))


def test_an_unreachable_redis_with_a_password_keeps_it_out_of_health_and_problems(tmp_path, caplog):
    url = f"redis://{USER}:{USER_PASSWORD}@127.0.0.1:{free_port()}/0"  # nothing listens
    caplog.set_level("INFO")
    with TestClient(create_app(_settings(url, tmp_path))) as c:  # starts: Redis being away is no config fault
        health = c.get("/health")
        assert health.status_code == 503
        r = c.post("/scenarios", json=short_scenario())
        assert r.status_code == 503 and r.headers["content-type"].startswith("application/problem+json")
        metrics = c.get("/metrics")
        assert "raildyn_redis_up 0.0" in metrics.text
        _no_secret(health.text, r.text, metrics.text)
    _no_secret(caplog.text)


def test_serve_refuses_a_wrong_password_naming_the_url_without_it(server):
    srv = server[0]
    bad = f"redis://{USER}:{WRONG}@127.0.0.1:{srv.port}/0"
    env = {**service_env(_settings(bad, Path("/nonexistent"))), "PY": sys.executable, "RAILDYN_PORT": str(free_port())}
    p = subprocess.run(["bash", "scripts/serve"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode != 0
    assert f"redis://{USER}:***@127.0.0.1:{srv.port}/0 refused the credentials" in p.stderr
    _no_secret(p.stdout, p.stderr)
