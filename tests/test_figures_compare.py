"""The compare figure carries the two models' data (read back from the matplotlib lines), their
difference, the critical contact and limits where they belong; axes are scaled to the data; the
tornado, root-locus and track figures say what they show. Synthetic series, no simulator."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from raildyn_core.post import safety
from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.report import figures, figures_analysis, figures_compare, figures_modal
from raildyn_core.report.figures_base import new_figure, scale_to_data
from tests.synthetic import synthetic_series

LIMIT = 0.0015


def _pair(creep_scale: float = 1.0) -> dict[str, TimeSeries]:
    lin, non = synthetic_series(1.0), synthetic_series(1.1)
    # a known critical contact in the non-linear run: wheelset 3 right (contact 4) 1.5 times the others
    for ts in (lin, non):
        ts.creepage = ts.creepage * creep_scale
    non.creepage[4] *= 1.5
    # a known critical wheelset for the displacement on the track: wheelset 2
    non.y_rel_mm[1] *= 3.0
    return {"linear": lin, "nonlinear": non}


def _lines(fig) -> dict[str, np.ndarray]:
    return {ln.get_gid(): np.asarray(ln.get_ydata()) for ax in fig.axes for ln in ax.lines if ln.get_gid()}


def test_overlay_lines_carry_each_models_series_and_their_difference():
    series = _pair()
    fig = figures_compare.compare_figure(series, "t", creepage_limit=LIMIT, start_s=5.0)
    lines = _lines(fig)
    assert {f"{m}:{q}" for m in ("linear", "nonlinear", "diff") for q in figures_compare.QUANTITIES} <= set(lines)
    for i, p in enumerate(("centre", "front", "rear")):
        for m in ("linear", "nonlinear"):
            np.testing.assert_array_equal(lines[f"{m}:acc_{p}"], series[m].acc[i])
        np.testing.assert_allclose(lines[f"diff:acc_{p}"], series["linear"].acc[i] - series["nonlinear"].acc[i])
    for m in ("linear", "nonlinear"):
        ts = series[m]
        np.testing.assert_array_equal(lines[f"{m}:creepage"], ts.creepage[4])  # the critical contact
        np.testing.assert_array_equal(lines[f"{m}:y_rel"], np.abs(ts.y_rel_mm[1]))  # the critical wheelset
        yq = ts.wheel_y_n / ts.wheel_q_n
        w = int(np.argmax(np.abs(series["nonlinear"].wheel_y_n / series["nonlinear"].wheel_q_n)[:, 1000:].max(axis=1)))
        np.testing.assert_allclose(lines[f"{m}:y_q"], yq[w])
        non_y = series["nonlinear"].wheel_y_n
        ws = int(np.argmax(np.abs(non_y[0::2] + non_y[1::2])[:, 1000:].max(axis=1)))  # window from 5 s
        np.testing.assert_allclose(lines[f"{m}:sum_y"], (ts.wheel_y_n[2 * ws] + ts.wheel_y_n[2 * ws + 1]) / 1e3)
    # the two models differ in the data, so equal lines would mean one model drawn twice
    assert not np.array_equal(lines["linear:acc_front"], lines["nonlinear:acc_front"])
    titles = " ".join(ax.get_title(loc="left") for ax in fig.axes)
    assert "wheelset 3 right" in titles and "wheelset 2" in titles


def test_limits_drawn_when_near_the_data_named_when_far():
    small = figures_compare.compare_figure(_pair(0.01), "small", creepage_limit=LIMIT)
    ax = next(a for a in small.axes if "creepage" in a.get_title(loc="left"))
    peak = max(np.abs(ln.get_ydata()).max() for ln in ax.lines)
    assert peak < LIMIT / 50
    lo, hi = ax.get_ylim()
    assert hi < 2 * peak  # scaled to the data, not to the far limit: no flat line at zero
    assert not any(np.allclose(ln.get_ydata(), LIMIT) for ln in ax.lines)
    notes = " ".join(t.get_text() for t in ax.texts)
    assert "validity limit 0.0015" in notes and "off scale" in notes

    near = figures_compare.compare_figure(_pair(1.0), "near", creepage_limit=LIMIT)
    ax = next(a for a in near.axes if "creepage" in a.get_title(loc="left"))
    assert any(np.allclose(ln.get_ydata(), LIMIT) for ln in ax.lines)  # the limit line
    assert ax.get_ylim()[1] >= LIMIT


def test_scale_to_data_keeps_a_constant_signal_visible():
    ax = new_figure((4, 3)).subplots()
    scale_to_data(ax, [np.zeros(10)], [(1.0, "limit")])
    lo, hi = ax.get_ylim()
    assert lo < 0 < hi and hi < 1.0


def test_compare_figure_needs_both_models_and_common_times():
    series = _pair()
    with pytest.raises(ValueError, match="nonlinear"):
        figures_compare.render_compare({"linear": series["linear"]}, "t", creepage_limit=LIMIT)
    other = synthetic_series(1.0, duration_s=5.0)
    with pytest.raises(ValueError, match="same times"):
        figures_compare.render_compare({"linear": series["linear"], "nonlinear": other}, "t", creepage_limit=LIMIT)


@pytest.mark.slow  # two renderings of a 13 x 16 in figure: a few seconds
def test_compare_renders_png_and_svg_of_the_stated_size():
    series = _pair()
    png = figures_compare.render_compare(series, "Scenario X42", "png", creepage_limit=LIMIT)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert (int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")) == (1300, 1600)
    svg = figures_compare.render_compare(series, "Scenario X42", "svg", creepage_limit=LIMIT)
    assert ET.fromstring(svg).tag == "{http://www.w3.org/2000/svg}svg"
    assert b"Scenario X42" in svg and b"linear - non-linear" in svg


def test_clearance_comes_from_the_vehicle():
    assert figures_compare.sigma_of(None) == 0.012  # paper Table 1
    assert figures_compare.sigma_of({"sigma": 0.01}) == 0.01
    p = figures_compare.panels(_pair(), creepage_limit=LIMIT, sigma_m=0.01)
    rel = next(x for x in p if x.key == "y_rel")
    assert rel.limits[0][0] == pytest.approx(5.0)  # flange contact at sigma / 2, mm
    yq = next(x for x in p if x.key == "y_q")
    assert [v for v, _ in yq.limits] == [safety.Y_Q_LIMIT, -safety.Y_Q_LIMIT]


def test_tornado_labels_name_the_parameter_and_its_unit_and_set_constants_apart():
    rows = [{"parameter": "k_yb", "unit": "N/m", "critical_speed_elasticity": 0.4, "comfort_elasticity": 0.1},
            {"parameter": "a_b", "unit": "m", "critical_speed_elasticity": -0.2, "comfort_elasticity": 0.05},
            {"parameter": "g", "unit": "m/s^2", "critical_speed_elasticity": 0.9, "comfort_elasticity": 0.0},
            {"parameter": "nu", "unit": "-", "critical_speed_elasticity": 0.01, "comfort_elasticity": 0.0}]
    assert figures_analysis.parameter_label(rows[0]) == "primary lateral stiffness k_yb (N/m)"
    assert figures_analysis.parameter_label(rows[3]) == "Poisson's ratio of steel nu"
    fig = new_figure((10, 5))
    ax = fig.subplots()
    figures_analysis._tornado_panel(ax, rows, "critical_speed_elasticity", "x", top=15)
    pos = {t.get_text(): t.get_position()[1] for t in ax.get_yticklabels()}
    consts = [y for label, y in pos.items() if " g " in f" {label} " or " nu" in label]
    design = [y for label, y in pos.items() if "k_yb" in label or "a_b" in label]
    assert len(consts) == 2 and len(design) == 2
    assert max(consts) < min(design)  # below the design parameters, though g has the largest elasticity
    assert any("physical constants" in t.get_text() for t in ax.texts)
    assert all(name in figures_analysis.PARAMETER_DESCRIPTIONS for name in
               ("m_c", "k_yc", "k_xb", "gamma_e", "mu", "sigma", "E", "nu", "g"))


def test_root_locus_labels_are_unique_and_the_legend_is_outside_the_axes():
    modes = [{"label": lab, "frequency_hz": [1.0 + k, 1.1 + k], "damping_ratio": [0.1, 0.05]}
             for k, lab in enumerate(["bogie hunting", "bogie hunting", "carbody yaw"] + [f"m{i}" for i in range(11)])]
    labels = figures_modal._unique_labels(modes)
    assert len(set(labels)) == len(labels) == 14
    assert labels[:2] == ["bogie hunting (1 of 2)", "bogie hunting (2 of 2)"]
    colors = {figures_modal._mode_style(k)["color"] for k in range(14)}
    assert len(colors) == 14
    svg = figures_modal.render_root_locus({"speeds_kmh": [100, 200], "modes": modes}, "svg").decode()
    assert "bogie hunting (2 of 2)" in svg and "stability limit" in svg


def test_track_figure_is_against_distance_when_the_speed_is_known():
    raw = figures.render("track", {"linear": synthetic_series(1.0)}, "t", "svg", speed_kmh=180.0).decode()
    assert "distance travelled (m)" in raw and "time (s)" in raw and "wheelset 1 (leading)" in raw
