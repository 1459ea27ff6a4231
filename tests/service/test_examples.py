"""The Swagger UI examples and the example files say what they run: the paper's printed wavelengths, the
frequency in their title, the name the modal analysis gives the mode they excite."""

from __future__ import annotations

import json
import re

import pytest

from app import examples
from app.client import load_request
from app.models import BatchCreate
from raildyn_core.analysis import modes
from raildyn_core.report.paper_tables import TABLE_ROWS
from raildyn_core.schema.scenario import HarmonicTrack, Scenario

from .utils import ROOT

#: names used in the descriptions -> the label of raildyn_core.analysis.modes
MODE_NAMES = {"carbody yaw": "carbody yaw", "lower sway": "carbody lower sway (yaw-roll)",
              "upper sway": "carbody upper sway (yaw-roll)"}


def _frequency(scenario: Scenario) -> float:
    assert isinstance(scenario.track, HarmonicTrack)
    return scenario.speed_ms / scenario.track.wavelength_at(scenario.speed_ms)


TABLE_EXAMPLES = {k: v for k, v in examples.SCENARIOS.items() if v["summary"].startswith("Table")}


@pytest.mark.parametrize("key", sorted(TABLE_EXAMPLES))
def test_table_example_runs_the_printed_row_at_its_frequency(key):
    ex = TABLE_EXAMPLES[key]
    sc = Scenario.model_validate(ex["value"])
    f_title = float(re.search(r"([\d.]+) Hz", ex["summary"]).group(1))
    # the printed wavelength of that table row
    printed = {(v, f): w for v, f, w, *_ in TABLE_ROWS}
    assert sc.track.wavelength_m == printed[(sc.speed_kmh, f_title)]
    # and the frequency of the title to 1 % (the 100 km/h 0.46 Hz row's misprinted wavelength is 1 % off)
    assert _frequency(sc) == pytest.approx(f_title, rel=0.011)


@pytest.mark.parametrize("key", sorted(TABLE_EXAMPLES))
def test_the_mode_an_example_names_is_the_mode_at_its_frequency(key):
    ex = TABLE_EXAMPLES[key]
    sc = Scenario.model_validate(ex["value"])
    named = [label for word, label in MODE_NAMES.items() if word in ex["description"]]
    assert len(named) == 1, ex["description"]
    f = _frequency(sc)
    nearest = min((m for m in modes(sc.speed_kmh)["modes"] if m["frequency_hz"] > 0),
                  key=lambda m: abs(m["frequency_hz"] - f))
    assert nearest["label"] == named[0]
    assert abs(nearest["frequency_hz"] - f) < 0.05 * f
    # the 0.78 Hz mode is the carbody yaw; "hunting" only as the paper's word, in quotes
    assert "hunting" not in ex["description"].replace("'carbody hunting'", "")


def _sweep_frequencies(body: dict) -> list[tuple[float, float]]:
    return [(s.speed_kmh, _frequency(s)) for s in BatchCreate.model_validate(body).expanded()]


def test_the_078hz_sweep_example_is_at_078hz_at_every_speed():
    ex = examples.BATCHES["sweep"]
    assert "0.78 Hz" in ex["summary"] and "0.78 Hz" in ex["value"]["title"]
    runs = _sweep_frequencies(ex["value"])
    assert len(runs) == 9 and {v for v, _ in runs} == {100, 150, 200}
    assert all(f == pytest.approx(0.78, rel=1e-12) for _, f in runs)


def test_every_example_is_accepted():
    for ex in examples.SCENARIOS.values():
        Scenario.model_validate(ex["value"])
    for ex in examples.BATCHES.values():
        assert BatchCreate.model_validate(ex["value"]).expanded()


def test_the_example_sweep_file_is_a_078hz_sweep():
    path = ROOT / "examples" / "sweep_078hz.json"
    kind, body = load_request(path.read_text())
    assert kind == "batch" and "sweep" in body
    runs = _sweep_frequencies(body)
    assert len(runs) == 9 and all(f == pytest.approx(0.78, rel=1e-12) for _, f in runs)


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.json")), ids=lambda p: p.name)
def test_every_example_file_is_valid_json(path):
    assert isinstance(json.loads(path.read_text()), dict | list)
