"""scripts/schemathesis_hooks.py builds, for a schema-valid mapping, a recording the service accepts: what
makes POST /tracks and /track-files' positive cases exercise the parser instead of its refusal (#20)."""

from __future__ import annotations

import importlib.util
import random
import warnings

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from raildyn_core.track.recording import RecordingMapping, import_recording

from .utils import ROOT

spec = importlib.util.spec_from_file_location("schemathesis_hooks", ROOT / "scripts" / "schemathesis_hooks.py")
hooks = importlib.util.module_from_spec(spec)
spec.loader.exec_module(hooks)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    SCHEMA = schemathesis.openapi.from_path(str(ROOT / "openapi" / "openapi.json"))


@pytest.mark.parametrize("path", ["/tracks", "/track-files"])
def test_a_built_recording_is_accepted_for_every_generated_mapping(path: str):
    op = SCHEMA[path]["POST"]

    @given(op.as_strategy())
    @settings(max_examples=40, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    def check(case):
        mapping = {k: v for k, v in hooks.distinct_columns(case.body).items() if k not in ("csv", "file")}
        text = hooks.recording_csv(mapping, random.Random(len(str(mapping))))
        doc = import_recording(RecordingMapping(csv=text, **mapping))
        # chainage and step as built: 150-450 m at most 2000 rows, resampled at step_m when given
        assert doc["samples"] >= 8 and doc["length_m"] > 0
        if mapping.get("step_m"):
            assert doc["step_m"] == mapping["step_m"]

    check()


def test_only_a_column_named_as_the_chainage_is_renamed():
    assert hooks.distinct_columns({"chainage_column": "0", "alignment_column": " 0 "})["alignment_column"] == "0'"
    kept = {"chainage_column": "km", "alignment_columns": ["km '", "r"]}
    assert hooks.distinct_columns(kept) == kept
    long = {"chainage_column": "a" * 199 + "'", "alignment_column": "a" * 199 + "'"}
    assert hooks.distinct_columns(long)["alignment_column"] == "a" * 199 + "~"
