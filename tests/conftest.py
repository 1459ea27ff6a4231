"""Suite-wide collection rule for the fast loop (``bash scripts/test -m "not slow"``, README "Tests")."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

# a module marked slow as a whole: `pytestmark = pytest.mark.slow` or a list that starts with it
_WHOLE_MODULE_SLOW = re.compile(r"^pytestmark = \[?pytest\.mark\.slow\b", re.M)


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """With ``-m "not slow"``, do not even import a module whose every test is slow: its tests would be
    deselected anyway, and importing schemathesis, Playwright and the like costs seconds of the loop."""
    if config.getoption("markexpr", "") != "not slow" or collection_path.suffix != ".py":
        return None
    if collection_path.name.startswith("test_") and _WHOLE_MODULE_SLOW.search(collection_path.read_text()):
        return True
    return None
