"""The ``raildyn`` command's input files: JSON documents, vehicle overrides, a contact geometry."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def read_json(path: str) -> Any:
    text = sys.stdin.read() if path == "-" else Path(path).read_text()
    return json.loads(text)


def vehicle_file(path: str | None) -> dict:
    if path is None:
        return {}
    data = read_json(path)
    if not isinstance(data, dict):
        raise ValueError("vehicle file must hold a JSON object of parameter overrides")
    return data.get("vehicle", data)


def geometry_file(path: str | None) -> Any:
    """A --contact-geometry file: the geometry object (or a request holding one), or "paper", as JSON."""
    if path is None:
        return None
    from raildyn_core.schema.contact_geometry import ContactGeometry

    data = read_json(path)
    return data if data == "paper" else ContactGeometry.model_validate(data.get("contact_geometry", data))
