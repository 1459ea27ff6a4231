"""The results page at / (issue 25 item 3): with API keys the page holds no data and needs no key; it asks
for one, its script sends it as a Bearer header (never in a URL) and it lists only that key's objects. In
headless Chromium, a finished batch is listed with its status and links."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from service.config import Settings
from tests.browser import browser, needs_browser

from .conftest import KEY_A, KEY_B
from .test_owners import As
from .utils import LiveServer, Workers, poll_status, short_scenario

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def test_page_holds_no_data_and_the_listing_is_per_key(keyed: TestClient):
    a, b = As(keyed, KEY_A), As(keyed, KEY_B)
    sid_a = a.post("/scenarios", json=short_scenario(181)).json()["id"]
    bid_a = a.post("/batches", json={"title": "A's sweep", "scenarios": [short_scenario(182),
                                                                          short_scenario(183)]}).json()["id"]
    sid_b = b.post("/scenarios", json=short_scenario(184)).json()["id"]
    page = keyed.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert sid_a not in page.text and sid_b not in page.text and 'type="password"' in page.text
    assert keyed.get("/recent").status_code == 401  # the listing itself needs the key
    mine = a.get("/recent")
    assert mine.status_code == 200
    assert sid_a in mine.text and bid_a in mine.text and "A&#39;s sweep" in mine.text
    assert sid_b not in mine.text
    theirs = b.get("/recent").text
    assert sid_b in theirs and sid_a not in theirs and bid_a not in theirs
    assert "/" not in keyed.get("/openapi.json").json()["paths"]


def test_without_keys_the_page_lists_at_once(client: TestClient):
    sid = client.post("/scenarios", json=short_scenario(185)).json()["id"]
    page = client.get("/").text
    assert sid in page and "queued" in page and 'type="password"' not in page


@pytest.mark.slow
@needs_browser
def test_a_finished_batch_is_listed_in_chromium(keyed_settings: Settings):
    workers = Workers(keyed_settings)
    server = LiveServer(keyed_settings)
    try:
        workers.start(1)
        with httpx.Client(base_url=server.url, timeout=30) as http:
            a, b = As(http, KEY_A), As(http, KEY_B)
            both = [short_scenario(150, 0.5), short_scenario(200, 0.5)]
            bid = a.post("/batches", json={"title": "0.5 mm at two speeds", "scenarios": both}).json()["id"]
            other = b.post("/scenarios", json=short_scenario(230)).json()["id"]
            assert poll_status(a, f"/batches/{bid}?include_results=false")["status"] == "finished"
        urls: list[str] = []
        with browser() as br:
            page = br.new_page(viewport={"width": 1280, "height": 900})
            page.on("request", lambda r: urls.append(r.url))
            page.goto(server.url + "/", wait_until="networkidle")
            assert page.locator("#batches").count() == 0  # nothing before a key
            page.fill("#key", KEY_A)
            page.click("#key-form button[type=submit]")
            row = page.locator(f"#batches tr[data-id='{bid}']")
            row.locator(".status.finished").wait_for(timeout=30_000)
            text = row.inner_text()
            links = row.locator("a").evaluate_all("els => els.map(e => e.getAttribute('href'))")
            scenario_rows = page.locator("#scenarios tbody tr").count()
            body = page.inner_text("body")
            ARTIFACTS.mkdir(exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "results-page.png"), full_page=True)
    finally:
        server.stop()
        workers.stop_all()
    assert "0.5 mm at two speeds" in text and "2 / 0 / 2" in text and "100 %" in text
    assert f"/batches/{bid}/report" in links and f"/batches/{bid}/figures/sweep.png" in links
    assert scenario_rows == 2 and other not in body  # only this key's objects
    assert urls and not any(KEY_A in u for u in urls)  # the key never went into a URL
