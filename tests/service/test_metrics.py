"""``GET /metrics``: the Prometheus text parses (prometheus_client's own parser), counts what the workers did
(jobs by outcome, durations, blob bytes equal to what the store holds), what waits and who serves, and
is protected by the API keys or the metrics key."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from app.main import create_app
from app.metrics import RedisCollector, exposition
from service.config import Settings
from service.metrics import DURATION_BUCKETS, RATE_SLOT_S, RATE_SLOTS, JobMetrics

from .utils import ROOT, poll_status, service_env, short_scenario, wait_until

KEY, METRICS_KEY = "user-key-0123456789", "scraper-key-0123456789"
# a 25 mm isolated defect at 200 km/h unloads a wheel within 0.3 s (test_simulation_errors)
WHEEL_LIFT = {"speed_kmh": 200, "track": {"type": "isolated", "amplitude_mm": 25.0}, "models": ["nonlinear"],
              "duration_s": 2, "sample_rate_hz": 100}


def parse(text: str) -> dict[str, dict[tuple, float]]:
    """{sample name: {sorted label items: value}} of an exposition."""
    out: dict[str, dict[tuple, float]] = {}
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            out.setdefault(s.name, {})[tuple(sorted(s.labels.items()))] = s.value
    return out


def value(m: dict, name: str, **labels: str) -> float:
    return m[name][tuple(sorted(labels.items()))]


def scrape(c: TestClient, **headers: str) -> dict:
    r = c.get("/metrics", headers=headers)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/plain")
    return parse(r.text)


def test_counters_kept_in_redis_expose_as_a_consistent_histogram_and_rate(redis):
    jm = JobMetrics(redis, "raildyn")
    durations = [0.05, 0.3, 0.3, 7.0, 50_000.0]  # the last beyond every bucket: only +Inf holds it
    for d in durations:
        jm.started("scenario")
        jm.ended("scenario", "finished", d, blob_bytes=1000)
    jm.started("domain")
    jm.ended("domain", "failed", 1.0)
    # three finished in a complete slot of the last minute count for the rate; one older does not
    now = time.time()
    for _ in range(3):
        jm.ended("scenario", "finished", 0.1, now=now - RATE_SLOT_S)
    jm.ended("scenario", "finished", 0.1, now=now - RATE_SLOT_S * (RATE_SLOTS + 3))
    m = parse(exposition([RedisCollector(redis, "raildyn", ["raildyn"], lambda r: 0)], histogram=_histogram())
              .decode())
    assert value(m, "raildyn_redis_up") == 1
    assert value(m, "raildyn_jobs_started_total", kind="scenario") == 5
    assert value(m, "raildyn_jobs_finished_total", kind="scenario") == 9
    assert value(m, "raildyn_jobs_failed_total", kind="domain") == 1
    assert value(m, "raildyn_blob_bytes_written_total") == 5000
    buckets = {float(dict(k)["le"]): v for k, v in m["raildyn_job_duration_seconds_bucket"].items()
               if dict(k)["kind"] == "scenario"}
    assert sorted(buckets) == [*DURATION_BUCKETS, float("inf")]
    counts = [buckets[b] for b in sorted(buckets)]
    assert counts == sorted(counts)  # cumulative
    assert buckets[0.1] == 1 + 4 and buckets[0.5] == 3 + 4 and buckets[10.0] == 4 + 4
    assert buckets[float("inf")] == value(m, "raildyn_job_duration_seconds_count", kind="scenario") == 9
    assert value(m, "raildyn_job_duration_seconds_sum", kind="scenario") == pytest.approx(sum(durations) + 0.4)
    assert value(m, "raildyn_jobs_per_second", kind="scenario") == pytest.approx(3 / (RATE_SLOT_S * RATE_SLOTS))


def _histogram():
    from app.metrics import request_histogram

    return request_histogram()


def test_an_unreachable_redis_is_a_zero_up_gauge_not_an_error(settings):
    from tests.redis_server import free_port

    down = settings.model_copy(update={"redis_url": f"redis://127.0.0.1:{free_port()}/0"})
    with TestClient(create_app(down)) as c:
        m = scrape(c)
    assert value(m, "raildyn_redis_up") == 0
    assert "raildyn_queue_depth" not in m


def _blob_bytes_on_disk(root: str) -> int:
    # the runs' files, not the deployment's own label (service.deployment writes it once, not through a run)
    return sum(p.stat().st_size for p in Path(root).rglob("*")
               if p.is_file() and ".tmp" not in p.parts and p.name != "deployment.json")


@pytest.mark.slow  # a worker and three runs: a few seconds
def test_metrics_count_the_workers_jobs_the_queue_and_the_requests(client, workers, settings):
    ids = [client.post("/scenarios", json=short_scenario(speed_kmh=v)).json()["id"] for v in (150, 200)]
    failing = client.post("/scenarios", json=WHEEL_LIFT).json()["id"]
    m = scrape(client)
    assert value(m, "raildyn_queue_depth", queue=settings.queue) == 3  # no worker yet: all three wait
    assert value(m, "raildyn_workers_live") == 0 and value(m, "raildyn_tasks_pending") == 3
    workers.start(1)
    for sid in [*ids, failing]:
        poll_status(client, f"/scenarios/{sid}", 120)
    m = wait_until(lambda: (lambda m: m if value(m, "raildyn_jobs_failed_total", kind="scenario") >= 1 else None)(
        scrape(client)), 10, what="the failure counted")
    assert value(m, "raildyn_queue_depth", queue=settings.queue) == 0
    assert value(m, "raildyn_workers_live") == 1 and value(m, "raildyn_tasks_pending") == 0
    assert value(m, "raildyn_jobs_started_total", kind="scenario") == 3
    assert value(m, "raildyn_jobs_finished_total", kind="scenario") == 2
    assert value(m, "raildyn_jobs_failed_total", kind="scenario") == 1
    assert value(m, "raildyn_job_duration_seconds_count", kind="scenario") == 3
    assert value(m, "raildyn_jobs_per_second", kind="scenario") >= 0
    # every byte the workers wrote is in the store (nothing was deleted), and nothing else is
    written = value(m, "raildyn_blob_bytes_written_total")
    assert written > 0 and written == _blob_bytes_on_disk(settings.blob_url)
    # a figure the API renders and stores counts too
    assert client.get(f"/scenarios/{ids[0]}/figures/compare.png").status_code == 200
    m = scrape(client)
    assert value(m, "raildyn_blob_bytes_written_total") == _blob_bytes_on_disk(settings.blob_url) > written
    # request latency by route template, never by raw path
    routes = {dict(k)["route"] for k in m["raildyn_http_request_duration_seconds_count"]}
    assert "/scenarios/{scenario_id}" in routes and "/scenarios" in routes
    assert not any(sid in r for r in routes for sid in ids)
    polls = value(m, "raildyn_http_request_duration_seconds_count", method="GET", route="/scenarios/{scenario_id}",
                  status="2xx")
    assert polls >= 3


def test_metrics_need_a_key_when_keys_are_set(settings):
    cases = (({"api_keys": KEY}, [KEY]), ({"api_keys": KEY, "metrics_key": METRICS_KEY}, [KEY, METRICS_KEY]),
             ({"metrics_key": METRICS_KEY}, [METRICS_KEY]))
    for update, good in cases:
        with TestClient(create_app(settings.model_copy(update=update))) as c:
            for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {good[0]}"}):
                r = c.get("/metrics", headers=headers)
                assert r.status_code == 401, (update, headers)
                assert r.headers["www-authenticate"].startswith("Bearer")
                assert r.headers["content-type"].startswith("application/problem+json")
            for key in good:
                scrape(c, Authorization=f"Bearer {key}")


def test_request_latency_of_several_processes_is_summed_in_multiprocess_mode(tmp_path, monkeypatch):
    from app.metrics import request_histogram

    d = tmp_path / "prometheus"  # made by the first process that needs it
    code = ("from app.metrics import request_histogram\n"
            "h = request_histogram()\n"
            "for _ in range({n}): h.labels('GET', '/health', '2xx').observe(0.003)\n")
    env = {**service_env(Settings()), "PROMETHEUS_MULTIPROC_DIR": str(d)}
    for n in (2, 5):  # two API processes, one after the other (their files stay)
        subprocess.run([sys.executable, "-c", code.format(n=n)], cwd=ROOT, env=env, check=True, timeout=60)
    monkeypatch.setenv("PROMETHEUS_MULTIPROC_DIR", str(d))
    m = parse(exposition([], request_histogram()).decode())
    assert value(m, "raildyn_http_request_duration_seconds_count", method="GET", route="/health", status="2xx") == 7
