"""Swagger UI and ReDoc work on a closed network: headless Chromium with every request not to 127.0.0.1
refused loads /docs, runs an example with "Try it out" and sees the 202; /redoc renders the operations."""

from __future__ import annotations

from urllib.parse import urlsplit

import httpx
import pytest

from app.docs import ASSETS, ASSETS_URL
from tests.browser import browser, needs_browser

# the fast loop (-m "not slow") leaves these out: headless Chromium: about 20 s
pytestmark = pytest.mark.slow


def test_pages_load_their_assets_from_the_service(live_server):
    for page in ("/docs", "/redoc"):
        html = httpx.get(live_server + page, timeout=10).text
        assert "cdn." not in html and "https://" not in html.replace("https://fastapi.tiangolo.com", "")
    for name in ASSETS:
        r = httpx.get(f"{live_server}{ASSETS_URL}/{name}", timeout=10)
        assert r.status_code == 200 and len(r.content) > 1000, name


def _offline_page(b, blocked: list[str]):
    context = b.new_context(viewport={"width": 1280, "height": 1000})

    def route(r):
        if urlsplit(r.request.url).hostname == "127.0.0.1":
            r.continue_()
        else:  # the network is cut off: anything else is refused and remembered
            blocked.append(r.request.url)
            r.abort()

    context.route("**/*", route)
    return context.new_page()


@needs_browser
def test_swagger_ui_runs_an_example_offline(live_server):
    blocked: list[str] = []
    errors: list[str] = []
    with browser() as b:
        page = _offline_page(b, blocked)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(live_server + "/docs", wait_until="networkidle")
        page.wait_for_selector("#operations-scenarios-submit_scenario", timeout=30_000)
        op = page.locator("#operations-scenarios-submit_scenario")
        op.locator(".opblock-summary").click()
        op.locator("button.try-out__btn").click()
        op.locator("button.execute").click()
        status = op.locator(".live-responses-table tbody .response-col_status").first
        status.wait_for(timeout=30_000)
        code = status.inner_text().strip()
        body = op.locator(".live-responses-table tbody .response-col_description").first.inner_text()
    assert not blocked, blocked
    assert not errors, errors
    assert code == "202", body
    assert '"status"' in body and '"deduplicated"' in body


@needs_browser
def test_redoc_renders_offline(live_server):
    blocked: list[str] = []
    with browser() as b:
        page = _offline_page(b, blocked)
        page.goto(live_server + "/redoc", wait_until="networkidle")
        page.locator("h2", has_text="Submit Scenario").first.wait_for(timeout=30_000)
        text = page.inner_text("body")
    assert not blocked, blocked
    assert "Get Batch" in text and "raildyn" in text


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_docs_pages_are_not_in_the_schema(live_server, page):
    paths = httpx.get(live_server + "/openapi.json", timeout=10).json()["paths"]
    assert page not in paths and not any(p.startswith(ASSETS_URL) for p in paths)


@needs_browser
def test_swagger_ui_uploads_a_recording_file(live_server, tmp_path):
    """POST /track-files in Swagger UI: a file picker and the mapping's fields; the upload answers 201."""
    from .test_tracks import recording

    csv_file = tmp_path / "km12.csv"
    csv_file.write_text(recording())
    blocked: list[str] = []
    with browser() as b:
        page = _offline_page(b, blocked)
        page.goto(live_server + "/docs", wait_until="networkidle")
        op = page.locator("#operations-tracks-upload_track_file")
        op.wait_for(timeout=30_000)
        op.locator(".opblock-summary").click()
        op.locator("button.try-out__btn").click()
        rows = op.locator("tr.parameters")
        rows.nth(1).locator("input[type=text]").fill(";")  # delimiter
        rows.nth(2).locator("input[type=text]").fill("km")  # chainage_column
        rows.nth(3).locator("select").select_option("km")  # chainage_unit
        items = rows.nth(4).locator("input[type=text]")  # alignment_columns: [left rail, right rail]
        items.nth(0).fill("left_mm")
        items.nth(1).fill("right_mm")
        for optional in (5, 8, 9):  # Swagger prefills examples ("string"): alignment_column, gauge_column, step_m
            rows.nth(optional).locator("input[type=text]").fill("")
        rows.nth(12).locator("select").select_option("--")  # band: none
        op.locator("input[type=file]").set_input_files(str(csv_file))
        op.locator("button.execute").click()
        status = op.locator(".live-responses-table tbody .response-col_status").first
        status.wait_for(timeout=30_000)
        code = status.inner_text().strip()
        body = op.locator(".live-responses-table tbody .response-col_description").first.inner_text()
    assert not blocked, blocked
    assert code == "201", body
    assert '"length_m": 400' in body and '"quality"' in body
