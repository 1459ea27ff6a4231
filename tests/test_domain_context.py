"""The applicability domain in context (analysis.domain_context): quantities at the limit, UIC 518, figure."""

from __future__ import annotations

import numpy as np
import pytest

from raildyn_core.analysis import domain
from raildyn_core.analysis.domain_context import secondary_stroke_m, uic518_comparison
from raildyn_core.analysis.frequency_response import harmonic_response
from raildyn_core.analysis.modes import linear_system
from raildyn_core.post.timeseries import POINTS


@pytest.fixture(scope="module")
def linear_rows() -> dict:
    # judged on the linear model, whose harmonic steady state is known exactly (frequency_response)
    return domain({"speeds_kmh": [100.0, 200.0], "track": {"type": "harmonic", "wavelengths_m": [20.0, 60.0]},
                   "model": "linear"})


def test_quantities_at_the_limit_are_the_exact_steady_state_scaled_to_the_limit_amplitude(linear_rows):
    # the stroke comes from the run's states (y_c + h_c phi_c +- a_c alpha_c - y_b + h_b2 phi_b), the exact
    # response from (i omega I - A)^-1 B u: two independent paths. 200 Hz sampling of a <= 3 Hz sinusoid
    # finds its peak to cos(pi 3 / 200) = 0.1 %; 0.5 % is asked
    for row in linear_rows["rows"]:
        a = row["max_valid_amplitude_mm"]
        P, A, B = linear_system(row["speed_kmh"])
        r = harmonic_response(P, A, B, row["frequency_hz"])
        stroke_per_mm = np.abs(secondary_stroke_m(P, r["x"][:, None])).max() * 1e3
        assert row["secondary_stroke_at_limit_mm"] == pytest.approx(a * stroke_per_mm, rel=5e-3)
        acc = np.abs(r["acc"])
        assert row["carbody_acceleration_point"] == POINTS[int(np.argmax(acc))]
        assert row["carbody_acceleration_at_limit_ms2"] == pytest.approx(a * acc.max(), rel=5e-3)
        assert row["displacement_mm_at_limit"] == pytest.approx(a * r["displacement_m"].max() * 1e3, rel=5e-3)
        assert row["limited_by"] in ("creepage", "flange")
        # what bounded it is the criterion nearest its limit at the limit amplitude
        c, d = row["creepage_at_limit"] / 0.0015, row["displacement_mm_at_limit"] / 6.0
        assert (row["limited_by"] == "creepage") == (c >= d)


def test_uic518_comparison_uses_the_leaflet_band_of_the_speed(linear_rows):
    for row in linear_rows["rows"]:
        qn1, qn2 = (8.0, 10.0) if row["speed_kmh"] <= 120 else (5.0, 7.0)  # UIC 518: 80-120, 160-200 km/h
        assert (row["uic518_qn1_limit_mm"], row["uic518_qn2_limit_mm"]) == (qn1, qn2)
        a = row["max_valid_amplitude_mm"]
        assert row["valid_for_qn1"] is (a >= qn1) and row["valid_for_qn2"] is (a >= qn2)
        assert row["in_uic518_band"] is (row["wavelength_m"] <= 25.0)
    assert "domain_context" not in str(linear_rows["uic518"]) and linear_rows["uic518"]["band_m"] == [3.0, 25.0]
    # above the critical speed nothing is valid, whatever the amplitude
    c = uic518_comparison({"speed_kmh": 300.0, "max_valid_amplitude_mm": 0.0, "limited_by": "instability",
                           "wavelength_m": 20.0})
    assert not c["valid_for_qn1"] and not c["valid_for_qn2"] and "critical speed" in c["uic518_verdict"]


def test_unstable_rows_have_no_quantities_at_the_limit():
    r = domain({"speeds_kmh": [280.0], "track": {"type": "harmonic", "frequencies_hz": [1.0]}})
    row = r["rows"][0]
    assert row["limited_by"] == "instability" and row["secondary_stroke_at_limit_mm"] is None
    assert row["valid_for_qn1"] is False


@pytest.mark.slow
def test_random_rows_give_the_run_quantities_and_the_leaflet_limit():
    r = domain({"speeds_kmh": [100.0], "track": {"type": "random", "qualities": ["QN1"], "length_m": 1500.0}})
    row = r["rows"][0]
    # the random row runs at the paper's 4 mm, half the leaflet's 8 mm for QN1 at 100 km/h
    assert row["amplitude_limit_mm"] == 4.0 and row["uic518_limit_mm"] == 8.0
    assert row["covers_uic518_limit"] is False
    assert 0 < row["carbody_acceleration_ms2"] < 5 and 0 < row["secondary_stroke_mm"] < 100
    assert row["speed_kmh"] == 100.0 and isinstance(row["linear_model_valid"], bool)
    assert "says nothing" in row["uic518_verdict"]
    # with the leaflet's table the run is at the QN1 limit itself and the verdict speaks for QN1 tracks
    r = domain({"speeds_kmh": [100.0], "track": {"type": "random", "qualities": ["QN1"], "length_m": 1500.0,
                                                  "amplitude_table": "uic518"}})
    row = r["rows"][0]
    assert row["amplitude_limit_mm"] == 8.0 and row["covers_uic518_limit"] is True
    assert ("UIC 518 limit 8 mm" in row["uic518_verdict"]) and row["secondary_stroke_mm"] > 0


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_domain_map_figure(linear_rows):
    from raildyn_core.report.figures_analysis import render_domain_map

    png = render_domain_map(linear_rows, "png")
    w, h = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    # the size users get, stated here (not read from the code's table): 8 x 5.5 in at 100 dpi
    assert png[:4] == b"\x89PNG" and (w, h) == (800, 550)
    svg = render_domain_map(linear_rows, "svg").decode()
    assert "UIC 518 alignment limit QN1" in svg and "UIC 518 alignment limit QN2" in svg
    with pytest.raises(ValueError, match="no rows"):
        render_domain_map({"rows": []})


def test_isolated_row_on_the_linear_model_scales_the_one_millimetre_response():
    from raildyn_core.analysis.domain_context import secondary_stroke_max_mm
    from raildyn_core.schema.scenario import Scenario

    r = domain({"speeds_kmh": [100.0], "track": {"type": "isolated", "length_m": 10.0}, "model": "linear"})
    row = r["rows"][0]
    a = row["max_valid_amplitude_mm"]
    one = Scenario(speed_kmh=100.0, track={"type": "isolated", "amplitude_mm": 1.0, "length_m": 10.0, "start_m": 5.0},
                   models=["linear"])
    # the linear model is linear in the amplitude: every quantity at the limit is a x its 1 mm value
    assert row["secondary_stroke_at_limit_mm"] == pytest.approx(a * secondary_stroke_max_mm(one, "linear"), rel=1e-6)
    assert row["displacement_mm_at_limit"] == pytest.approx(a * row["max_displacement_mm_per_mm_linear"], rel=1e-6)
    assert row["in_uic518_band"] is True and row["uic518_qn1_limit_mm"] == 8.0
