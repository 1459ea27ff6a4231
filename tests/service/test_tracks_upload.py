"""A recording's mapping as the document states it and as the service reads it (issue #20): column names
read as the header is, delimiters that can separate cells, one column per role, and a form whose fields
carry what a form can (text, never JSON null)."""

from __future__ import annotations

import csv
import io
import re

import numpy as np
import pytest
from fastapi.testclient import TestClient

from .conftest import KEY_A
from .test_errors import problem
from .test_owners import As


def written(delimiter: str, header: list[str], step_m: float = 0.5, n: int = 400) -> str:
    """A recording written by the csv module with ``delimiter``: chainage m, centreline mm, gauge mm."""
    x = np.arange(n) * step_m
    z = 2.0 * np.sin(2 * np.pi * x / 12.0)
    buf = io.StringIO()
    w = csv.writer(buf, delimiter=delimiter, lineterminator="\n")
    w.writerow(header)
    w.writerows(zip(map(repr, x.tolist()), map(repr, z.tolist()), ["1435.0"] * n, strict=True))
    return buf.getvalue()


def form_schema(client: TestClient) -> dict:
    doc = client.get("/openapi.json").json()
    ref = doc["paths"]["/track-files"]["post"]["requestBody"]["content"]["multipart/form-data"]["schema"]["$ref"]
    return doc["components"]["schemas"][ref.rsplit("/", 1)[1]]


def test_column_names_are_read_without_surrounding_spaces_as_the_header_is(keyed: TestClient):
    a = As(keyed, KEY_A)
    text = written(",", [" km ", "y_mm", "gauge"])
    body = {"csv": text, "chainage_column": "km", "alignment_column": " y_mm\t", "gauge_column": "gauge "}
    r = a.post("/tracks", json=body)
    assert r.status_code == 201, r.text
    assert r.json()["cleaning"]["centreline"] == "y_mm" and r.json()["gauge_mm"]["mean"] == 1435.0
    form = {"chainage_column": " km", "alignment_column": "y_mm ", "gauge_column": " gauge"}
    by_file = a.post("/track-files", data=form, files={"file": ("x.csv", text.encode())})
    assert by_file.status_code == 201 and by_file.json()["id"] == r.json()["id"]  # the same parsed track
    # a name of spaces alone names no column: refused by the field, as the document's pattern says
    r = a.post("/tracks", json=body | {"gauge_column": "  "})
    assert problem(r, 422)["errors"][0]["field"].endswith("gauge_column")
    pattern = keyed.get("/openapi.json").json()["components"]["schemas"]["RecordingMapping"]["properties"][
        "chainage_column"]["pattern"]
    assert re.search(pattern, "  ") is None and re.search(pattern, " km ")


@pytest.mark.parametrize("delimiter", [",", ";", "\t", " ", "|", "1", ".", "e", "-", "\x00", "é", '"', "\n", "\r"])
def test_a_delimiter_is_accepted_exactly_when_the_document_admits_it(keyed: TestClient, delimiter: str):
    """Any one character the schema admits separates the cells of a file the csv module writes with it
    (digits, '.', 'e' and '-' too: cells holding them are quoted); '"' and line breaks cannot."""
    pattern = form_schema(keyed)["properties"]["delimiter"]["pattern"]
    text = written(delimiter if delimiter not in '"\n\r' else ",", ["km", "y mm", "gauge"])
    r = As(keyed, KEY_A).post("/tracks", json={"csv": text, "delimiter": delimiter, "chainage_column": "km",
                                               "alignment_column": "y mm"})
    if re.fullmatch(pattern, delimiter):
        assert r.status_code == 201, r.text
        assert r.json()["samples"] == 400
    else:
        assert problem(r, 422)["errors"][0]["field"].endswith("delimiter")


def test_the_chainage_column_cannot_be_the_alignment(keyed: TestClient):
    a = As(keyed, KEY_A)
    text = written(",", ["km", "y_mm", "gauge"])
    for alignment in ({"alignment_column": "km"}, {"alignment_columns": ["y_mm", " km"]}):
        r = a.post("/tracks", json={"csv": text, "chainage_column": "km"} | alignment)
        assert "chainage column cannot also be an alignment column" in problem(r, 422)["detail"]


def test_the_form_declares_what_a_form_carries(keyed: TestClient):
    """A form field is text: no field of the form offers null (a generator sent the text "null" for it, a
    422); unknown fields are refused and declared so; exactly one of the two alignment fields."""
    schema = form_schema(keyed)
    assert schema["additionalProperties"] is False and "$ref" not in str(schema.get("allOf"))
    for name, prop in schema["properties"].items():
        branches = prop.get("anyOf", [prop])
        assert all(b.get("type") not in (None, "null") for b in branches), name
    assert schema["allOf"] == [{"anyOf": [{"required": ["alignment_columns"]}, {"required": ["alignment_column"]}]}]
    assert schema["dependentSchemas"] == {"alignment_columns": {"properties": {"alignment_column": False}}}
    a = As(keyed, KEY_A)
    text = written(";", ["km", "left", "right"]).replace("1435.0", "-3.0")
    base = {"chainage_column": "km", "delimiter": ";"}
    # every optional field left out: the defaults hold
    r = a.post("/track-files", data=base | {"alignment_columns": ["left", "right"]}, files={"file": ("x.csv", text)})
    assert r.status_code == 201, r.text
    # each band the form admits is accepted; the text "null" is no band
    for band in schema["properties"]["band"]["enum"]:
        r = a.post("/track-files", data=base | {"alignment_column": "left", "band": band},
                   files={"file": ("x.csv", text)})
        assert r.status_code == 201 and r.json()["cleaning"]["band"] == band, r.text
    r = a.post("/track-files", data=base | {"alignment_column": "left", "band": "null"},
               files={"file": ("x.csv", text)})
    assert problem(r, 422)["errors"][0]["field"].endswith("band")
    r = a.post("/track-files", data=base | {"alignment_column": "left", "colour": "red"},
               files={"file": ("x.csv", text)})
    assert problem(r, 422)["errors"][0]["field"] == "colour"
    both = base | {"alignment_column": "left", "alignment_columns": ["left", "right"]}
    assert problem(a.post("/track-files", data=both, files={"file": ("x.csv", text)}), 422)
