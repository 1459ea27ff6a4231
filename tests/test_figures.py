"""Every figure renders to a valid PNG of the stated size and to well-formed SVG, without a display."""

import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.report import figures, figures_analysis, figures_base, figures_modal
from tests.synthetic import synthetic_series

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _series(scale: float) -> TimeSeries:
    return synthetic_series(scale, fs=200.0, duration_s=10.0)


SERIES = {"linear": _series(1.0), "nonlinear": _series(1.1)}
SWEEP = [{"amplitude_mm": a, "max_creepage": 1e-3 * a * w, "label": f"wheelset {w}"}
         for a in (0.1, 0.5, 1.0, 2.0) for w in (1, 2, 3, 4)]
LOCUS = {"speeds_kmh": [50, 100, 150, 200],
         "modes": [{"label": "lower sway", "frequency_hz": [0.5, 0.5, 0.51, 0.52],
                    "damping_ratio": [0.12, 0.1, 0.09, 0.08]},
                   {"label": "hunting", "frequency_hz": [1.0, 2.0, None, 4.0],
                    "damping_ratio": [0.2, 0.1, None, -0.05]}]}


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE
    length, chunk = struct.unpack(">I4s", data[8:16])
    assert chunk == b"IHDR" and length == 13
    return struct.unpack(">II", data[16:24])


#: The sizes users get, stated here on their own (not read from figures.SIZE_IN): PNG pixels (width,
#: height) at 100 dpi with both models side by side, and with one model. A change of the table, of the
#: DPI or of the layout (a tight bounding box) fails here.
PX_TWO_MODELS = {"acceleration": (1100, 800), "creepage": (1100, 450), "track": (800, 450), "psd": (1100, 450),
                 "forces": (1100, 700)}
PX_ONE_MODEL = {"acceleration": (600, 800), "creepage": (600, 450), "track": (800, 450), "psd": (600, 450),
                "forces": (600, 700)}
PX_DOMAIN_SWEEP, PX_ROOT_LOCUS = (800, 500), (1100, 450)


def _check_svg(data: bytes, px: tuple[int, int]) -> ET.Element:
    root = ET.fromstring(data)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    # matplotlib writes SVG sizes in points (72 per inch), the PNG is at 100 dots per inch
    vb = [float(v) for v in root.attrib["viewBox"].split()]
    assert vb[2:] == pytest.approx([px[0] * 0.72, px[1] * 0.72])
    return root


def test_every_figure_name_has_a_stated_size():
    assert set(figures.FIGURE_NAMES) == set(PX_TWO_MODELS) == set(PX_ONE_MODEL)


@pytest.mark.parametrize("name", figures.FIGURE_NAMES)
@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_every_figure_name_renders_png_of_the_stated_size(name):
    data = figures.render(name, SERIES, "100 km/h, harmonic 1 mm, 0.46 Hz", "png")
    assert _png_size(data) == PX_TWO_MODELS[name]


@pytest.mark.parametrize("name", figures.FIGURE_NAMES)
@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_every_figure_name_renders_well_formed_svg(name):
    data = figures.render(name, SERIES, "100 km/h, harmonic 1 mm", "svg")
    _check_svg(data, PX_TWO_MODELS[name])


@pytest.mark.parametrize("name", figures.FIGURE_NAMES)
def test_single_model_figure_has_its_own_stated_size(name):
    data = figures.render(name, {"nonlinear": SERIES["nonlinear"]}, "one model")
    assert _png_size(data) == PX_ONE_MODEL[name]


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_domain_sweep_and_root_locus_render_png_and_svg():
    png = figures_analysis.render_domain_sweep(SWEEP, "png", title="100 km/h harmonic 0.46 Hz")
    assert _png_size(png) == PX_DOMAIN_SWEEP
    _check_svg(figures_analysis.render_domain_sweep(SWEEP, "svg"), PX_DOMAIN_SWEEP)
    png = figures_modal.render_root_locus(LOCUS, "png", title="linear model")
    assert _png_size(png) == PX_ROOT_LOCUS
    _check_svg(figures_modal.render_root_locus(LOCUS, "svg"), PX_ROOT_LOCUS)


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_titles_labels_and_limit_appear_in_the_figure():
    # SVG keeps text as glyph paths, but matplotlib writes each string in a comment next to it
    raw = figures.render("creepage", SERIES, "Scenario X42", "svg", creepage_limit=0.002).decode()
    for text in ("Scenario X42", "validity limit 0.002", "wheelset 4", "time (s)", "non-linear (Polach)"):
        assert text in raw
    raw = figures.render("acceleration", SERIES, "Scenario X42", "svg").decode()
    assert "Scenario X42" in raw and "carbody centre" in raw and "above rear bogie" in raw


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_output_is_deterministic():
    a = figures.render("track", SERIES, "t", "svg")
    b = figures.render("track", SERIES, "t", "svg")
    assert a == b
    assert figures.render("track", SERIES, "t", "png") == figures.render("track", SERIES, "t", "png")


def test_unknown_name_and_format_are_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError, match="acceleration, creepage, track"):
        figures.render("hunting", SERIES, "t")
    with pytest.raises(ValueError, match="png, svg"):
        figures.render("track", SERIES, "t", "jpg")
    with pytest.raises(ValueError):
        figures.render("track", {}, "t")
    with pytest.raises(ValueError):
        figures_analysis.render_domain_sweep([], "png")
    with pytest.raises(ValueError):
        figures_modal.render_root_locus({"speeds_kmh": [100], "modes": [{"label": "m", "frequency_hz": [1, 2],
                                                                   "damping_ratio": [0.1, 0.1]}]})


def test_long_series_is_thinned_but_keeps_its_peaks():
    t = np.arange(200_000) / 200.0
    y = np.sin(2 * np.pi * 0.5 * t)
    y[123_457] = 5.0
    tt, yy = figures_base.thin(t, y)
    assert len(tt) <= figures_base.MAX_POINTS_PER_LINE
    assert yy.max() == 5.0 and np.all(np.diff(tt) >= 0)
