"""Bounded responses (issue 21, item 3): the time series is streamed in chunks of rows, a page of it
(``offset``, ``limit``, ``stride``, ``max_points``) is exactly that slice of the whole, and the API keeps
answering ``/health`` while a large series downloads, without holding the series in its memory."""

from __future__ import annotations

import csv
import io
import threading
import time
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from service.config import Settings

from .utils import LiveServer, poll_status, short_scenario


def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def test_a_page_is_the_slice_of_the_whole_series(client: TestClient, workers) -> None:
    workers.start(1)
    sid = client.post("/scenarios", json=short_scenario()).json()["id"]
    poll_status(client, f"/scenarios/{sid}")
    url = f"/scenarios/{sid}/timeseries"
    whole = client.get(url, params={"model": "nonlinear"}).json()
    n = whole["samples"]
    assert n == 201 and whole["total_samples"] == n and (whole["offset"], whole["stride"]) == (0, 1)
    full_csv = _rows(client.get(url, params={"model": "nonlinear", "format": "csv"}).text)
    assert len(full_csv) == n

    for offset, limit, stride in [(0, 50, 1), (37, 100, 3), (150, 1000, 1), (200, 1, 1), (0, None, 7)]:
        params = {"model": "nonlinear", "offset": offset, "stride": stride, **({"limit": limit} if limit else {})}
        stop = n if limit is None else min(n, offset + limit)
        page = client.get(url, params=params).json()
        assert page["samples"] == len(range(offset, stop, stride)) and page["offset"] == offset
        assert page["total_samples"] == n
        assert page["columns"] == {k: v[offset:stop:stride] for k, v in whole["columns"].items()}
        assert _rows(client.get(url, params={**params, "format": "csv"}).text) == full_csv[offset:stop:stride]

    thin = client.get(url, params={"model": "nonlinear", "max_points": 20}).json()
    assert thin["samples"] <= 20 and thin["stride"] == 11  # ceil(201 / 20)
    assert thin["columns"]["t_s"] == whole["columns"]["t_s"][::11]
    past = client.get(url, params={"offset": 10_000}).json()
    assert past["samples"] == 0 and all(v == [] for v in past["columns"].values())
    assert list(_rows(client.get(url, params={"offset": 10_000, "format": "csv"}).text)) == []
    for bad in ({"offset": -1}, {"limit": 0}, {"max_points": 0}):
        r = client.get(url, params=bad)
        assert r.status_code == 422 and list(bad) == [e["field"] for e in r.json()["errors"]]


def _rss_anon_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("RssAnon:"):
            return int(line.split()[1])
    raise AssertionError("no RssAnon")


@pytest.mark.slow
def test_health_answers_while_a_large_series_downloads_and_the_api_never_holds_it(
        settings: Settings, workers) -> None:
    # 120 s of the linear model at 1 kHz: 120001 samples, a 38 MB series, 41 MB of CSV
    big = {**short_scenario(), "models": ["linear"], "duration_s": 120, "sample_rate_hz": 1000}
    server = LiveServer(settings)
    try:
        workers.start(1)
        with httpx.Client(base_url=server.url, timeout=30) as http:
            sid = http.post("/scenarios", json=big).json()["id"]
            poll_status(http, f"/scenarios/{sid}", 120)
            http.get(f"/scenarios/{sid}/timeseries", params={"limit": 10})  # the route's imports, once
        base_kb = _rss_anon_kb(server.proc.pid)
        got: dict[str, float] = {}

        def download() -> None:
            t0 = time.monotonic()
            with httpx.stream("GET", f"{server.url}/scenarios/{sid}/timeseries", params={"format": "csv"},
                              timeout=120) as r:
                got["status"] = r.status_code
                got["bytes"] = sum(len(c) for c in r.iter_bytes())
            got["seconds"] = time.monotonic() - t0

        thread = threading.Thread(target=download)
        thread.start()
        latencies, peak_kb = [], base_kb
        with httpx.Client(base_url=server.url, timeout=10) as http:
            while thread.is_alive():
                t0 = time.monotonic()
                assert http.get("/health").status_code == 200
                latencies.append(time.monotonic() - t0)
                peak_kb = max(peak_kb, _rss_anon_kb(server.proc.pid))
                time.sleep(0.05)
        thread.join()
        assert got["status"] == 200 and got["bytes"] > 35e6, got
        # the download lasted and health was asked throughout: 7 requests in a 2.2 s download once, with
        # another test run sharing the cores (each /health 0.04-0.44 s)
        assert len(latencies) >= 5, (got, latencies)
        assert max(latencies) < 1.0, sorted(latencies)[-5:]
        # the process's own memory grew by far less than the 38 MB series (or its 41 MB of CSV): chunks only
        assert (peak_kb - base_kb) * 1024 < 20e6, (peak_kb - base_kb, got)
        print(f"\nCSV {got['bytes'] / 1e6:.1f} MB in {got['seconds']:.1f} s; /health p50 "
              f"{sorted(latencies)[len(latencies) // 2] * 1e3:.0f} ms, max {max(latencies) * 1e3:.0f} ms over "
              f"{len(latencies)} requests; API anonymous memory +{(peak_kb - base_kb) / 1024:.1f} MB")
    finally:
        server.stop()
