"""The track-type registry (raildyn_core/track/spec.py): one list of types feeds the scenario schema's union,
the builder, the title and duration, the CLI's message naming the choices and the API's problem locations;
a new type is one module and one name in track/__init__.py."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import TypeAdapter, ValidationError

import raildyn_core
from raildyn_core import track
from raildyn_core.schema.scenario import Scenario
from raildyn_core.track.spec import TrackSpec, register

# one valid spec of every registered type: the test fails when a type is added without one here
EXAMPLES = {
    "harmonic": {"type": "harmonic", "amplitude_mm": 1.0, "wavelength_m": 40.0},
    "isolated": {"type": "isolated", "amplitude_mm": 1.0},
    "random": {"type": "random", "length_m": 500.0},
    "measured": {"type": "measured", "x_m": [0.0, 10.0, 20.0, 30.0, 40.0], "zeta_mm": [0.0, 1.0, 0.0, -1.0, 0.0]},
}


def _discriminator_tags(schema: dict) -> list[str]:
    track_schema = schema["properties"]["track"]
    refs = [item["$ref"].rsplit("/", 1)[-1] for item in track_schema["oneOf"]]
    mapping = {ref.rsplit("/", 1)[-1]: tag for tag, ref in track_schema["discriminator"]["mapping"].items()}
    return [mapping[r] for r in refs]


def test_the_registry_is_the_schema_union_in_its_order():
    assert track.TRACK_TAGS == tuple(track.TRACK_TYPES)
    assert _discriminator_tags(Scenario.model_json_schema()) == list(track.TRACK_TAGS)
    assert set(track.TRACK_TAGS) == set(EXAMPLES)
    # the order the published schema has always had (openapi/openapi.json)
    assert track.TRACK_TAGS == ("harmonic", "isolated", "random", "measured")


@pytest.mark.parametrize("tag", sorted(EXAMPLES))
def test_every_type_validates_to_its_class_and_builds_titles_and_runs(tag):
    spec = TypeAdapter(track.Track).validate_python(EXAMPLES[tag])
    assert type(spec) is track.TRACK_TYPES[tag] and isinstance(spec, TrackSpec)
    sc = Scenario.model_validate({"speed_kmh": 100.0, "track": EXAMPLES[tag]})
    assert sc.title().startswith("100 km/h, ") and len(sc.title()) > len("100 km/h, ")
    duration = sc.resolved_duration_s()
    assert duration > 0
    irr = track.build_irregularity(EXAMPLES[tag], sc.speed_ms, duration)  # from the dict, through the union
    assert isinstance(irr, track.Irregularity)
    assert 0 <= sc.track.default_evaluation_start_s(duration) < duration


@pytest.mark.parametrize("tag, given", [("sine", "'sine'"), ({}, "{}"), (["harmonic"], "['harmonic']")])
def test_an_unknown_tag_names_every_registered_choice(tag, given):
    # an unhashable tag (found by the schema fuzzing) is refused like any other, not a TypeError
    with pytest.raises(ValidationError) as e:
        Scenario.model_validate({"speed_kmh": 100.0, "track": {"type": tag}})
    assert f"track.type is {given}: give one of " + ", ".join(track.TRACK_TAGS) in str(e.value)


def test_the_api_strips_every_registered_tag_from_a_field_location():
    from app.problems import field_errors

    for tag in track.TRACK_TAGS:
        errors = field_errors([{"loc": ("body", "track", tag, "amplitude_mm"), "msg": "bad", "type": "x"}])
        assert errors[0].field == "track.amplitude_mm", tag
    kept = field_errors([{"loc": ("body", "track", "sine", "amplitude_mm"), "msg": "bad", "type": "x"}])
    assert kept[0].field == "track.sine.amplitude_mm"  # what is not a tag stays


def test_a_type_must_declare_a_single_literal_tag_and_a_new_one():
    class Untagged(TrackSpec):
        type: str

    with pytest.raises(TypeError, match="Literal"):
        register(Untagged)
    harmonic = track.TRACK_TYPES["harmonic"]
    with pytest.raises(ValueError, match="registered already"):
        register(type("Other", (harmonic,), {"__module__": __name__}))
    assert track.TRACK_TYPES["harmonic"] is harmonic


# a track type of its own: a straight, ideal track (zeta = 0), to show what adding one takes
_STRAIGHT = '''
"""A straight, ideal track: zeta = 0 (the test's new type)."""
from typing import Literal

import numpy as np
from pydantic import Field

from .base import Irregularity
from .spec import TrackSpec, register


class Straight(Irregularity):
    def _evaluate(self, s):
        return np.zeros_like(s), np.zeros_like(s), np.zeros_like(s)


@register
class StraightTrack(TrackSpec):
    """Straight, ideal track."""

    type: Literal["straight"]
    length_m: float = Field(default=100.0, gt=0)

    def irregularity(self, speed_ms, duration_s):
        return Straight()

    def front_wheelset_start(self, a_c, a_b):
        return 0.0

    def default_duration_s(self, speed_ms):
        return self.length_m / speed_ms

    def describe(self, speed_ms):
        return f"straight track over {self.length_m:g} m"
'''

_USE_IT = """
import json
from raildyn_core.schema.scenario import Scenario
from raildyn_core.track import build_irregularity
from app.problems import field_errors
sc = Scenario.model_validate({"speed_kmh": 72, "track": {"type": "straight", "length_m": 200}})
irr = build_irregularity(sc.track, sc.speed_ms, sc.resolved_duration_s())
schema = Scenario.model_json_schema()
loc = field_errors([{"loc": ("body", "track", "straight", "length_m"), "msg": "m", "type": "t"}])[0].field
try:
    Scenario.model_validate({"speed_kmh": 72, "track": {"type": "sine"}})
except Exception as e:
    refused = str(e)
print(json.dumps({"title": sc.title(), "duration": sc.resolved_duration_s(), "zeta": irr.evaluate(
    __import__("numpy").array([5.0]))[0].tolist(), "schema": schema, "loc": loc, "refused": refused}))
"""


def test_a_new_type_is_one_module_and_one_name(tmp_path):
    # a copy of the core with the module added and its name put in the import line, nothing else
    core = tmp_path / "raildyn_core"
    shutil.copytree(Path(raildyn_core.__file__).parent, core, ignore=shutil.ignore_patterns("__pycache__"))
    (core / "track" / "straight.py").write_text(_STRAIGHT)
    init = core / "track" / "__init__.py"
    line = "from raildyn_core.track import harmonic, isolated, random, measured  # noqa: F401  isort: skip\n"
    assert line in init.read_text()
    init.write_text(init.read_text().replace(line, line.replace("measured", "measured, straight")))
    root = Path(raildyn_core.__file__).parents[1]  # app/ beside the copy of the core
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(root)]),
           "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    out = subprocess.run([sys.executable, "-c", _USE_IT], capture_output=True, text=True, env=env, timeout=300,
                         cwd=tmp_path)  # not the checkout, whose raildyn_core would come first
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["title"] == "72 km/h, straight track over 200 m"
    assert doc["duration"] == pytest.approx(10.0) and doc["zeta"] == [0.0]
    assert _discriminator_tags(doc["schema"]) == ["harmonic", "isolated", "random", "measured", "straight"]
    assert doc["loc"] == "track.length_m"  # the API's problem locations know the new tag
    assert "give one of harmonic, isolated, random, measured, straight" in doc["refused"]
