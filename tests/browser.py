"""Headless Chromium for the browser tests: Debian's /usr/bin/chromium driven by Playwright (which cannot
download a browser of its own here). Tests that need it skip, saying why, when either is missing."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")

_missing = ("/usr/bin/chromium absent (Debian package 'chromium' not installed)" if not CHROMIUM.exists() else
            "python package playwright not installed (pip install -e '.[dev]')"
            if importlib.util.find_spec("playwright") is None else None)
needs_browser = pytest.mark.skipif(_missing is not None, reason=_missing or "")


@contextmanager
def browser() -> Iterator[object]:
    """A Playwright Browser on the system Chromium, closed on exit."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        # without the background-networking flags Chromium keeps calling home, refused on a closed network
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync"])
        try:
            yield b
        finally:
            b.close()
