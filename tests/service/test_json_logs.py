"""``RAILDYN_LOG_FORMAT=json``: the API (uvicorn) and the workers write one JSON object a line, and every
job start, finish, failure and retry is a line with its event, ids and times."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import httpx
import pytest

from service.logging_json import JsonFormatter, job_event

from .utils import ROOT, Workers, free_port, long_scenario, service_env, short_scenario, wait_until

WHEEL_LIFT = {"speed_kmh": 200, "track": {"type": "isolated", "amplitude_mm": 25.0}, "models": ["nonlinear"],
              "duration_s": 2, "sample_rate_hz": 100}


def test_a_job_event_is_one_json_object_with_its_ids_and_time():
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append  # type: ignore[method-assign]
    log = logging.getLogger("test.json")
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        job_event(log, "job_finished", "scenario", "a" * 32, "job-1", duration_s=1.25)
    finally:
        log.removeHandler(handler)
    line = JsonFormatter().format(records[0])
    assert "\n" not in line
    doc = json.loads(line)
    assert (doc["event"], doc["kind"], doc["task_id"], doc["job_id"], doc["duration_s"]) == (
        "job_finished", "scenario", "a" * 32, "job-1", 1.25)
    assert doc["level"] == "INFO" and doc["logger"] == "test.json" and doc["task_id"] in doc["msg"]
    assert datetime.fromisoformat(doc["ts"]).utcoffset().total_seconds() == 0


def _lines(path: Path) -> list[dict]:
    """Every line of a log, each of which must be a JSON object."""
    out = []
    for line in path.read_text().splitlines():
        if line.strip():
            out.append(json.loads(line))  # a text line here fails the test
    return out


def _events(path: Path, event: str) -> list[dict]:
    return [d for d in _lines(path) if d.get("event") == event]


@pytest.mark.slow  # uvicorn, two workers in turn and a killed run: 30-55 s on a loaded machine
def test_api_and_worker_log_every_job_event_as_json(settings, tmp_path):
    s = settings.model_copy(update={"log_format": "json"})
    env = service_env(s)
    api_log, port = tmp_path / "api.log", free_port()
    with api_log.open("w") as out:
        api = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port",
                                str(port)], cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                               start_new_session=True)
    logs: list[Path] = []

    def worker() -> subprocess.Popen:
        logs.append(tmp_path / f"worker-{len(logs)}.log")
        with logs[-1].open("w") as out:
            return subprocess.Popen([sys.executable, "-m", "worker", "--log-level", "INFO"], cwd=ROOT, env=env,
                                    stdout=out, stderr=subprocess.STDOUT, start_new_session=True)

    base = f"http://127.0.0.1:{port}"
    procs = [api]
    try:
        wait_until(lambda: _up(base), 30, what="uvicorn")
        long_id = httpx.post(base + "/scenarios", json=long_scenario()).json()["id"]
        procs.append(worker())
        wait_until(lambda: httpx.get(f"{base}/scenarios/{long_id}").json()["status"] == "started", 60,
                   what="the long run to start")
        Workers.kill(procs[-1])  # the run is lost: the API's sweep re-enqueues it (a retry)
        retry = wait_until(lambda: _events(api_log, "job_retry"), 60, what="the API's retry line")[0]
        assert retry["task_id"] == long_id and retry["kind"] == "scenario" and retry["by"] == "api"
        assert retry["replaces"] != retry["job_id"] and "no sign of life" in retry["reason"]
        httpx.delete(f"{base}/scenarios/{long_id}")  # no need to run it to its end

        ok = httpx.post(base + "/scenarios", json=short_scenario()).json()["id"]
        bad = httpx.post(base + "/scenarios", json=WHEEL_LIFT).json()["id"]
        procs.append(worker())
        for sid in (ok, bad):
            wait_until(lambda sid=sid: httpx.get(f"{base}/scenarios/{sid}").json()["status"] in ("finished", "failed"),
                       120, what=f"{sid} to end")
        wait_until(lambda: _events(logs[-1], "job_failed"), 10, what="the failure line")
    finally:
        for p in procs:
            Workers.kill(p)
    started = {d["task_id"]: d for d in _events(logs[-1], "job_started")}
    assert set(started) >= {ok, bad}
    finished, failed = _events(logs[-1], "job_finished"), _events(logs[-1], "job_failed")
    assert [d["task_id"] for d in finished] == [ok] and [d["task_id"] for d in failed] == [bad]
    assert finished[0]["duration_s"] > 0 and finished[0]["blob_bytes"] > 0
    assert finished[0]["job_id"] == started[ok]["job_id"]
    assert failed[0]["failure_kind"] == "wheel_lift" and "wheel unloaded" in failed[0]["reason"]
    assert datetime.fromisoformat(finished[0]["ts"]) >= datetime.fromisoformat(started[ok]["ts"])
    # the first worker's log too is JSON from its first line (its start-up and RQ's own lines included)
    assert _events(logs[0], "job_started")[0]["task_id"] == long_id
    _lines(api_log)


def _up(base: str) -> bool:
    try:
        return httpx.get(base + "/health", timeout=1).status_code == 200
    except httpx.HTTPError:
        return False
