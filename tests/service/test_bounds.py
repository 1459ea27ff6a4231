"""Work bounded before it is built (issue 21, items 1, 3 and 6): each test reproduces a finding of the
attack at the size it was measured and checks the answer now.

- a batch's size is counted from its axes and refused (413) before anything is expanded;
- a request's planned work (integration steps, stored samples, the job time-out they imply) is
  estimated at admission and refused beyond the documented limits (422 naming estimate and limit);
- what the worker would reject is refused at the door (422 naming the field), never an `internal`;
- ``Location`` is never built from the request's Host header.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import httpx
import pytest

from service.config import Settings

from .utils import FAST, LiveServer, short_scenario


def problem(r: httpx.Response, status: int) -> dict:
    assert r.status_code == status, r.text[:500]
    assert r.headers["content-type"].startswith("application/problem+json")
    return r.json()


def _kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise AssertionError(f"no {field} in /proc/{pid}/status")


@pytest.fixture
def full_settings(redis, redis_url: str, tmp_path) -> Settings:
    """The service's own limits (the attack ran on them), not the suite's small batch limit."""
    return Settings(redis_url=redis_url, blob_url=str(tmp_path / "blobs"), **FAST)


@pytest.fixture
def live(full_settings: Settings):
    server = LiveServer(full_settings)
    yield server
    server.stop()


def _sweep(n_speeds: int, n_amplitudes: int) -> dict:
    return {"sweep": {"base": short_scenario(), "speeds_kmh": [100 + i * 0.1 for i in range(n_speeds)],
                      "amplitudes_mm": [0.01 + i * 0.001 for i in range(n_amplitudes)]}}


# ---------------------------------------------------------------- batch size before expansion


# These two once took seconds (6.9 s for the list: every scenario validated, then counted). Wall time under a
# loaded machine says little, so they check what made it fast: the answer is the count's 413 alone, and a
# part that validating or expanding would have refused (an unknown field) is never reached.


def test_600_by_600_sweep_is_refused_from_its_axes_within_200_mb(live: LiveServer, full_settings: Settings):
    sweep = _sweep(600, 600)
    sweep["sweep"]["base"]["never_validated"] = 1  # a 422 (extra field) if the sweep were validated or expanded
    body = json.dumps(sweep)
    assert len(body) < 20_000  # the attack's 10 kB request
    rss0 = _kib(live.proc.pid, "VmRSS")
    r = httpx.post(live.url + "/batches", content=body, headers={"content-type": "application/json"}, timeout=60)
    p = problem(r, 413)
    grown_mb = (_kib(live.proc.pid, "VmHWM") - rss0) / 1024
    assert grown_mb < 200, f"the API process grew by {grown_mb:.0f} MB"
    assert [e["field"] for e in p["errors"]] == ["sweep"], p["errors"]
    assert "360000" in p["detail"] and str(full_settings.max_batch_size) in p["detail"]


def test_100000_scenario_list_is_refused_by_its_count_before_validation(live: LiveServer, full_settings: Settings):
    n = 100_000
    scenarios = [short_scenario()] * n
    scenarios[-1] = {**short_scenario(), "never_validated": 1}  # a 422 on scenarios.99999 if items were validated
    body = json.dumps({"scenarios": scenarios})
    assert len(body) < full_settings.max_body_bytes  # so the count refuses it, not the body size
    r = httpx.post(live.url + "/batches", content=body, headers={"content-type": "application/json"}, timeout=60)
    p = problem(r, 413)
    assert [e["field"] for e in p["errors"]] == ["scenarios"], p["errors"]
    assert f"{n} scenarios" in p["detail"] and str(full_settings.max_batch_size) in p["detail"]


def test_ensemble_beyond_the_batch_limit_is_413(client, settings: Settings):
    n = settings.max_batch_size + 1
    body = {"ensemble": {"scenario": {"speed_kmh": 200, "track": {"type": "random"}, "duration_s": 2}, "n_seeds": n}}
    p = problem(client.post("/batches", json=body), 413)
    assert p["errors"][0]["field"] == "ensemble" and f"{n} seeds" in p["detail"]


def test_two_concurrent_200_by_200_sweeps_do_not_stall_a_status_poll(live: LiveServer):
    sid = httpx.post(live.url + "/scenarios", json=short_scenario(), timeout=30).json()["id"]
    body = json.dumps(_sweep(200, 200))
    answers: list[int] = []

    def post() -> None:
        answers.append(httpx.post(live.url + "/batches", content=body, timeout=60,
                                  headers={"content-type": "application/json"}).status_code)

    posters = [threading.Thread(target=post) for _ in range(2)]
    worst = 0.0
    with httpx.Client(base_url=live.url, timeout=30) as c:
        for t in posters:
            t.start()
        while any(t.is_alive() for t in posters) or not worst:
            t0 = time.perf_counter()
            assert c.get(f"/scenarios/{sid}").status_code == 200
            worst = max(worst, time.perf_counter() - t0)
            time.sleep(0.02)
    for t in posters:
        t.join()
    assert answers == [413, 413]
    # 19 s before the fix (the sweeps expanded on the event loop); 5 s still catches that on a loaded machine
    assert worst < 5.0, f"a status poll waited {worst:.2f} s (19 s before)"


# ---------------------------------------------------------------- planned work, stored samples, time-outs


def test_400_s_at_5000_hz_is_refused_by_the_stored_samples_limit(client, settings: Settings):
    body = {**short_scenario(), "duration_s": 400, "sample_rate_hz": 5000}  # 1.28 GB of blobs before
    p = problem(client.post("/scenarios", json=body), 422)
    (e,) = p["errors"]
    stored = 2 * (400 * 5000 + 1)  # both models, samples at 0 .. 400 s
    assert e["field"] == "sample_rate_hz" and e["type"] == "stored_samples"
    assert str(stored) in e["message"] and str(settings.max_stored_samples) in e["message"]
    # the longest run at the default rate with both models stays within it
    assert client.post("/scenarios", json={**short_scenario(), "duration_s": 3600, "sample_rate_hz": 200,
                                           "models": ["linear"]}).status_code == 202


def test_batch_planned_work_is_refused_beyond_the_limits(redis_url: str, tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app

    one = {**short_scenario(), "duration_s": 20}  # 2001 samples, 2 models: 4002 stored, 4002+ steps
    s = Settings(redis_url=redis_url, blob_url=str(tmp_path / "b"), max_batch_stored_samples=10 * 4002, **FAST)
    with TestClient(create_app(s)) as c:
        ok = {"sweep": {"base": one, "speeds_kmh": [100 + i for i in range(10)]}}
        assert c.post("/batches", json=ok).status_code == 202
        # the same scenario listed twice is stored once: counted once
        assert c.post("/batches", json={"scenarios": [one] * 10 + [{**one, "speed_kmh": 100}]}).status_code == 202
        p = problem(c.post("/batches", json={"sweep": {"base": one, "speeds_kmh": [100 + i for i in range(11)]}}), 422)
        assert p["errors"][0]["field"] == "sweep" and p["errors"][0]["type"] == "stored_samples"
        assert str(11 * 4002) in p["detail"] and str(10 * 4002) in p["detail"]
    s = Settings(redis_url=redis_url, blob_url=str(tmp_path / "b"), max_planned_steps=100_000, **FAST)
    with TestClient(create_app(s)) as c:
        p = problem(c.post("/batches", json={"scenarios": [{**one, "speed_kmh": 100 + i} for i in range(20)]}), 422)
        assert p["errors"][0]["field"] == "scenarios" and p["errors"][0]["type"] == "planned_work"
        assert "100000" in p["detail"] and "integration steps" in p["detail"]


def test_domain_of_20_by_20_rows_100_runs_600_s_is_refused(client, settings: Settings):
    body = {"speeds_kmh": [100 + 10 * i for i in range(20)], "max_runs": 100, "duration_s": 600,
            "track": {"type": "harmonic", "wavelengths_m": [20 + 5 * i for i in range(20)]}}
    p = problem(client.post("/analysis/domain", json=body), 422)  # accepted with a 26-day time-out before
    (e,) = p["errors"]
    assert e["field"] == "max_runs" and e["type"] == "planned_work"
    assert str(settings.max_planned_steps) in e["message"]


def test_no_job_time_out_exceeds_the_maximum(redis_url: str, tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app
    from service.storage import Storage

    domain = {"speeds_kmh": [100, 200], "track": {"type": "harmonic", "frequencies_hz": [0.46, 0.78, 1.21]}}
    s = Settings(redis_url=redis_url, blob_url=str(tmp_path / "b"), **FAST)
    with TestClient(create_app(s)) as c:
        aid = c.post("/analysis/domain", json=domain).json()["id"]
        sid = c.post("/scenarios", json={**short_scenario(), "duration_s": 3600, "models": ["nonlinear"],
                                         "sample_rate_hz": 50}).json()["id"]
        store: Storage = c.app.state.tasks.store  # type: ignore[attr-defined]
        timeouts = {"domain": store.get("domain", aid).timeout_s, "scenario": store.get("scenario", sid).timeout_s}
    assert all(0 < t <= s.max_job_timeout_s for t in timeouts.values()), timeouts
    # a maximum below what the example asks: refused naming the estimate and the maximum, not queued with less
    low = min(timeouts.values()) - 1
    s = Settings(redis_url=redis_url, blob_url=str(tmp_path / "b"), max_job_timeout_s=low, **FAST)
    with TestClient(create_app(s)) as c:
        c.app.state.redis.flushdb()  # type: ignore[attr-defined]
        p = problem(c.post("/analysis/domain", json=domain), 422)
        assert p["errors"][0]["type"] == "job_timeout" and f"maximum of {low} s" in p["detail"]
        p = problem(c.post("/scenarios", json={**short_scenario(), "duration_s": 3600, "models": ["nonlinear"],
                                               "sample_rate_hz": 50}), 422)
        assert p["errors"][0]["field"] == "duration_s" and f"maximum of {low} s" in p["detail"]


# ---------------------------------------------------------------- what the worker would reject


@pytest.mark.parametrize(("extra", "field"), [
    ({"duration_s": 1e-300}, "duration_s"),
    ({"duration_s": 0.001}, "duration_s"),  # one sample in the window
    ({"duration_s": 2, "evaluation_start_s": 1.999}, "evaluation_start_s"),
    ({"duration_s": None, "track": {"type": "random", "length_m": 1e-300}}, "duration_s"),
    ({"track": {"type": "measured", "x_m": [0, 1e300, 2e300, 3e300], "zeta_mm": [0, 1, 0, 1]}}, "track.x_m"),
    ({"track": {"type": "measured", "x_m": [0, 1e5, 2e5, 3e5], "zeta_mm": [0, 1, 0, 1]}}, "track.x_m"),
    ({"track": {"type": "measured", "x_m": [0, 1e-300, 2e-300, 3e-300], "zeta_mm": [0, 1, 0, 1]}}, "track.x_m"),
])
def test_inputs_the_worker_would_fail_on_are_refused_naming_the_field(client, extra: dict, field: str):
    body = {k: v for k, v in {**short_scenario(), **extra}.items() if v is not None}
    p = problem(client.post("/scenarios", json=body), 422)
    assert [e["field"] for e in p["errors"]] == [field], p
    listed = problem(client.post("/batches", json={"scenarios": [short_scenario(), body]}), 422)
    assert listed["errors"][0]["field"] == f"scenarios.1.{field}"


def test_the_refused_inputs_do_fail_the_core_run_when_let_through():
    """The class refused above is what the run itself cannot do: bypassing validation, the core fails."""
    from raildyn_core.schema.scenario import HarmonicTrack, MeasuredTrack, Scenario
    from raildyn_core.simulation.simulate import simulate

    harmonic = HarmonicTrack(type="harmonic", amplitude_mm=0.5, wavelength_m=71.22)
    tiny = Scenario.model_construct(**{**Scenario(speed_kmh=200, track=harmonic).__dict__, "duration_s": 1e-300})
    with pytest.raises(ValueError, match="fewer than two samples"):
        simulate(tiny)
    far = MeasuredTrack.model_construct(type="measured", x_m=[0, 1e300, 2e300, 3e300], zeta_mm=[0, 1, 0, 1])
    wide = Scenario.model_construct(**{**Scenario(speed_kmh=200, track=harmonic, duration_s=2).__dict__, "track": far})
    with pytest.raises(ValueError, match="finite"), pytest.warns(RuntimeWarning):
        simulate(wide)


def test_domain_runs_too_short_are_refused_naming_duration_s(client):
    from raildyn_core.analysis.domain_schema import MIN_RUN_S

    body = {"speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [0.78]}, "duration_s": 1e-300}
    p = problem(client.post("/analysis/domain", json=body), 422)
    assert p["errors"][0]["field"] == "duration_s" and f"{MIN_RUN_S:g}" in p["detail"]
    # the bound is the shortest run whose evaluation window (a harmonic run's last half) holds enough samples
    assert client.post("/analysis/domain", json={**body, "duration_s": MIN_RUN_S}).status_code == 202
    p = problem(client.post("/analysis/domain", json={**body, "duration_s": MIN_RUN_S * (1 - 1e-3)}), 422)
    assert p["errors"][0]["field"] == "duration_s"


def test_cli_refuses_a_run_too_short_with_exit_2(tmp_path):
    import subprocess
    import sys

    from .utils import ROOT, service_env

    path = tmp_path / "s.json"
    path.write_text(json.dumps({**short_scenario(), "duration_s": 1e-300}))
    env = service_env(Settings())
    r = subprocess.run([sys.executable, "-m", "raildyn_core", "run", str(path)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "duration_s" in r.stderr, r.stderr[-500:]


# ---------------------------------------------------------------- Location


def _created(c, host: str) -> dict[str, str]:
    h = {"host": host}
    return {
        "scenario": c.post("/scenarios", json=short_scenario(), headers=h).headers["location"],
        "batch": c.post("/batches", json={"scenarios": [short_scenario(150)]}, headers=h).headers["location"],
        "domain": c.post("/analysis/domain", headers=h, json={
            "speeds_kmh": [100], "track": {"type": "harmonic", "frequencies_hz": [0.78]}}).headers["location"],
    }


def test_location_is_relative_and_never_echoes_the_host_header(client):
    got = _created(client, "evil.example")
    assert all("evil" not in v for v in got.values()), got
    for kind, prefix in (("scenario", "/scenarios/"), ("batch", "/batches/"), ("domain", "/analysis/domain/")):
        assert got[kind].startswith(prefix) and len(got[kind]) == len(prefix) + 32, got
        assert client.get(got[kind]).status_code == 200


def test_location_starts_with_the_configured_base_url(redis_url: str, tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app

    base = "https://raildyn.example.org/api"
    s = Settings(redis_url=redis_url, blob_url=str(tmp_path / "b"), base_url=base + "/", **FAST)
    with TestClient(create_app(s)) as c:
        got = _created(c, "evil.example")
    assert got["scenario"].startswith(base + "/scenarios/") and got["batch"].startswith(base + "/batches/")
    assert got["domain"].startswith(base + "/analysis/domain/") and all("evil" not in v for v in got.values())


# ---------------------------------------------------------------- batch status under many polls


def _app_with(redis_url: str, tmp_path, **kw):
    from fastapi.testclient import TestClient

    from app.main import create_app

    return TestClient(create_app(Settings(redis_url=redis_url, blob_url=str(tmp_path / "b"), **{**FAST, **kw})))


def test_concurrent_batch_polls_share_one_build(redis_url: str, tmp_path, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    from app.api.routes import batches

    builds: list[float] = []
    real = batches._status_body

    def counted(*args, **kw):
        builds.append(time.perf_counter())
        time.sleep(0.2)  # a slow build (a 2000-scenario batch): the polls arriving meanwhile wait for it
        return real(*args, **kw)

    monkeypatch.setattr(batches, "_status_body", counted)
    with _app_with(redis_url, tmp_path, batch_status_max_age_s=60) as c:
        bid = c.post("/batches", json={"scenarios": [short_scenario(100 + i) for i in range(20)]}).json()["id"]
        with ThreadPoolExecutor(16) as pool:
            answers = list(pool.map(lambda _: c.get(f"/batches/{bid}"), range(64)))
        assert {r.status_code for r in answers} == {200}, [r.text for r in answers if r.status_code != 200][:2]
        assert len({r.content for r in answers}) == 1 and answers[0].json()["total"] == 20
        assert len(builds) == 1, f"{len(builds)} builds for 64 polls"
        # another page is another document; include_results=false leaves the rows out
        assert len(c.get(f"/batches/{bid}", params={"offset": 5, "limit": 3}).json()["results"]) == 3
        assert c.get(f"/batches/{bid}", params={"include_results": "false"}).json()["results"] is None
        assert len(builds) == 3
        # a deleted batch is gone at once, whatever was cached
        assert c.delete(f"/batches/{bid}").status_code == 204
        assert c.get(f"/batches/{bid}").status_code == 404


def test_batch_counts_lag_the_records_by_at_most_the_max_age(redis_url: str, tmp_path):
    with _app_with(redis_url, tmp_path, batch_status_max_age_s=0.5) as c:
        accepted = c.post("/batches", json={"scenarios": [short_scenario(100), short_scenario(120)]}).json()
        path = f"/batches/{accepted['id']}?include_results=false"
        assert c.get(path).json()["deleted"] == 0
        assert c.delete(f"/scenarios/{accepted['scenario_ids'][0]}").status_code == 204
        t0 = time.perf_counter()
        while c.get(path).json()["deleted"] != 1:
            assert time.perf_counter() - t0 < 0.5 + 0.5, "a deletion not counted after the max age"
            time.sleep(0.05)
    with _app_with(redis_url, tmp_path, batch_status_max_age_s=0) as c:  # 0: built on every request
        accepted = c.post("/batches", json={"scenarios": [short_scenario(130), short_scenario(140)]}).json()
        path = f"/batches/{accepted['id']}?include_results=false"
        assert c.get(path).json()["deleted"] == 0
        assert c.delete(f"/scenarios/{accepted['scenario_ids'][1]}").status_code == 204
        assert c.get(path).json()["deleted"] == 1


def test_a_cached_batch_status_is_never_served_to_another_key(redis_url: str, tmp_path, monkeypatch):
    from app.api.routes import batches

    owners: list[str | None] = []
    real = batches._status_body

    def counted(*args, **kw):
        from app.quota import current_owner

        owners.append(current_owner.get())
        return real(*args, **kw)

    monkeypatch.setattr(batches, "_status_body", counted)
    with _app_with(redis_url, tmp_path, batch_status_max_age_s=60, api_keys="key-a,key-b") as c:
        a, b = ({"authorization": f"Bearer {k}"} for k in ("key-a", "key-b"))
        bid = c.post("/batches", json={"scenarios": [short_scenario(101)]}, headers=a).json()["id"]
        codes = [c.get(f"/batches/{bid}", headers=h).status_code for h in (a, a, b, b)]
    # A's document is built once and served from the cache; B (not an owner) never gets it: its polls
    # are 404 and each one checks again rather than reading A's cached document
    assert codes == [200, 200, 404, 404], codes
    assert owners.count(owners[0]) == 1 and len(set(owners)) == 2, owners
