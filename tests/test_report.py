"""Batch report: the HTML holds the table and figures, escapes text, and loads in headless Chromium."""

import base64
import re
import shutil
import struct
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from raildyn_core.post.comfort import comfort
from raildyn_core.post.timeseries import TimeSeries
from raildyn_core.report import figures, figures_analysis
from raildyn_core.report.batch import batch_report_html, write_report
from tests.browser import browser, needs_browser
from tests.synthetic import synthetic_series

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
POINTS = ("centre", "front", "rear")


def _series(scale: float) -> TimeSeries:
    return synthetic_series(scale, fs=100.0, duration_s=12.0)


def _result(series: dict[str, TimeSeries]) -> dict:
    models = {}
    for m, ts in series.items():
        models[m] = {
            "acceleration": {p: {"max": float(np.abs(ts.acc[i]).max()), "rms": float(np.sqrt(np.mean(ts.acc[i] ** 2)))}
                             for i, p in enumerate(POINTS)},
            "critical_point": "centre",
            "creepage": {"max": float(ts.creepage.max()), "per_wheelset_max": [0.001] * 4},
            "flange_contact": False,
            "comfort": comfort(ts),
        }
    return {"models": models,
            "validity": {"creepage_limit": 0.0015, "max_creepage": 0.0011, "linear_model_valid": True},
            "compare": {"max_diff_pct": dict.fromkeys(POINTS, -9.09), "rms_diff_pct": dict.fromkeys(POINTS, -9.09),
                        "comfort_diff_pct": {"sperling_wz_diff_pct": dict.fromkeys(POINTS, -2.82),
                                             "en12299_cc_y_p95_diff_pct": dict.fromkeys(POINTS, -9.09)}}}


SERIES = {"linear": _series(1.0), "nonlinear": _series(1.1)}
SCENARIO = {"speed_kmh": 100.0, "track": {"type": "harmonic", "amplitude_mm": 1.0, "wavelength_m": 60.98}}


def _rows(with_figures: bool = True) -> list[dict]:
    figs = {}
    if with_figures:
        figs = {"acceleration": figures.render("acceleration", SERIES, "100 km/h, harmonic 1 mm"),
                "creepage": figures.render("creepage", SERIES, "100 km/h, harmonic 1 mm", "svg")}
    return [
        {"label": "Table 3: 100 km/h, 1 mm, 0.46 Hz", "scenario": SCENARIO, "result": _result(SERIES),
         "figures": figs, "extra": {"paper table": "3"},
         "reference": {"label": "paper", "models": {"linear": {"centre": {"max": 0.0068}, "front": {"max": 0.0502},
                                                               "rear": {"max": 0.0376}}}}},
        {"scenario": {"speed_kmh": 200.0, "track": {"type": "random", "quality": "QN2"}}, "result": None,
         "status": "failed", "error": "step too large <script>alert(1)</script>"},
        # a flat row as app.table produces it
        {"index": 2, "scenario_id": "abc123", "status": "finished", "speed_kmh": 150.0, "track_type": "isolated",
         "amplitude_mm": 5.0, "linear_centre_max_ms2": 0.1234, "linear_centre_rms_ms2": 0.05,
         "linear_critical_point": "centre", "linear_creepage_max": 0.003, "max_creepage": 0.003,
         "linear_model_valid": False},
    ]


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def _parse(page: str) -> _Collector:
    p = _Collector()
    p.feed(page)
    return p


def test_report_has_the_table_rows_and_no_script():
    page = batch_report_html(_rows(with_figures=False), "Paper study")
    doc = _parse(page)
    tags = [t for t, _ in doc.tags]
    assert "script" not in tags
    assert sum(1 for t, a in doc.tags if t == "table" and a.get("id") == "results") == 1
    assert sum(1 for t, a in doc.tags if t == "tbody" and a.get("class") == "scenario") == 3
    text = " ".join(doc.text)
    for s in ("Paper study", "Table 3: 100 km/h, 1 mm, 0.46 Hz", "100.0", "harmonic", "random QN2", "isolated",
              "0.1234", "-9.1 %", "linear model valid", "linear model NOT valid", "paper", "0.0502",
              "abc123", "Sperling", "paper table"):
        assert s in text, s
    # the error is shown as text, never as markup
    assert "<script>alert(1)</script>" in text


def test_report_shows_comfort_values_from_the_result():
    rows = _rows(with_figures=False)
    page = batch_report_html(rows[:1], "t")
    wz = rows[0]["result"]["models"]["linear"]["comfort"]["centre"]["sperling_wz"]
    assert 'id="comfort"' in page and f"{wz:.2f}" in page and "-2.8 %" in page
    # no comfort values, no comfort table
    rows[0]["result"]["models"]["linear"].pop("comfort")
    rows[0]["result"]["models"]["nonlinear"].pop("comfort")
    assert 'id="comfort"' not in batch_report_html(rows[:1], "t")


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_embedded_figures_are_the_given_bytes():
    rows = _rows()
    study = {"domain sweep": figures_analysis.render_domain_sweep(
        [{"amplitude_mm": a, "max_creepage": 1e-3 * a, "label": "wheelset 1"} for a in (0.5, 1.0, 2.0)])}
    page = batch_report_html(rows, "t", figures=study)
    srcs = [a["src"] for t, a in _parse(page).tags if t == "img"]
    assert len(srcs) == 3
    decoded = [base64.b64decode(s.split(",", 1)[1]) for s in srcs]
    assert decoded == [study["domain sweep"], rows[0]["figures"]["acceleration"], rows[0]["figures"]["creepage"]]
    assert srcs[0].startswith("data:image/png;base64,") and srcs[2].startswith("data:image/svg+xml;base64,")


@pytest.mark.slow  # over 0.9 s: out of the -m 'not slow' loop, in every full run
def test_write_report_writes_index_and_linked_figure_files(tmp_path):
    rows = _rows()
    study = {"sweep/1": b"\x89PNG\r\n\x1a\nfake-a", "sweep 1": b"\x89PNG\r\n\x1a\nfake-b"}
    index = write_report(tmp_path / "rep", rows, "t", figures=study)
    assert index == tmp_path / "rep" / "index.html"
    srcs = [a["src"] for t, a in _parse(index.read_text()).tags if t == "img"]
    assert len(srcs) == 4 and all(s.startswith("figures/") for s in srcs)
    assert len(set(srcs)) == 4  # names that sanitise alike do not overwrite each other
    files = {s: (index.parent / s).read_bytes() for s in srcs}
    assert set(files.values()) == {*study.values(), *rows[0]["figures"].values()}


HOSTILE = '<script>alert(1)</script>" onmouseover="alert(2)'


def test_text_from_the_rows_is_escaped_by_the_templates():
    # every user text that reaches the page: title, label, extra column, reference label, an unknown
    # model's name, a study figure's name (an attribute too) and a failed scenario's error
    rows = _rows(with_figures=False)
    rows[0]["label"] = HOSTILE
    rows[0]["extra"] = {HOSTILE: HOSTILE}
    rows[0]["reference"]["label"] = HOSTILE
    rows[0]["result"]["models"][HOSTILE] = rows[0]["result"]["models"]["linear"]
    rows[1]["error"] = HOSTILE
    page = batch_report_html(rows, HOSTILE, figures={HOSTILE: b"<svg/>"})
    doc = _parse(page)
    assert "script" not in [t for t, _ in doc.tags]
    assert not any(k.startswith("on") for _, attrs in doc.tags for k in attrs)
    assert "<script>" not in page and "&lt;script&gt;" in page
    text = " ".join(doc.text)
    assert text.count("<script>alert(1)</script>") >= 7  # shown as text in each of those places
    alts = [a["alt"] for t, a in doc.tags if t == "img"]
    assert alts == [f"{HOSTILE}: {HOSTILE}"]


def test_templates_ship_with_the_package():
    import fnmatch
    import tomllib
    from importlib.resources import files

    from raildyn_core.report.batch import TEMPLATE, environment

    names = environment().list_templates()
    assert TEMPLATE in names and "report.css" in names
    folder = files("raildyn_core") / "report" / "templates"
    assert all((folder / n).is_file() for n in names)
    # and the wheel carries them: every template is matched by the package data of pyproject.toml
    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    patterns = project["tool"]["setuptools"]["package-data"]["raildyn_core"]
    missing = [n for n in names if not any(fnmatch.fnmatch(f"report/templates/{n}", p) for p in patterns)]
    assert not missing


def _console_problems(stderr: str) -> list[str]:
    # Our page has no script, so any console message at all is a problem.
    return [line for line in stderr.splitlines() if ":CONSOLE" in line or "Uncaught" in line]


def _chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess:
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90, check=False)


needs_chromium = pytest.mark.skipif(not CHROMIUM.exists(),
                                    reason="/usr/bin/chromium absent (Debian package 'chromium' not installed)")


@needs_chromium
def test_console_check_catches_a_script_error(tmp_path):
    # guards the check below: a page with an uncaught error must be reported
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><body><script>undefinedFunction();</script></body></html>")
    proc = _chromium(["--dump-dom", bad.as_uri()], tmp_path / "profile")
    assert _console_problems(proc.stderr)


@pytest.mark.slow  # headless Chromium
@needs_chromium
def test_report_loads_in_headless_chromium_without_console_errors(tmp_path):
    rows = _rows()
    study = {"domain_sweep": figures_analysis.render_domain_sweep(
        [{"amplitude_mm": a, "max_creepage": 1e-3 * a * w, "label": f"wheelset {w}"}
         for a in (0.1, 0.5, 1.0, 2.0) for w in (1, 2)], title="100 km/h, 0.46 Hz")}
    index = write_report(tmp_path / "report", rows, "raildyn report test", figures=study)
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report.png"
    shot.unlink(missing_ok=True)

    proc = _chromium([f"--screenshot={shot}", "--window-size=1280,2000", index.as_uri()], tmp_path / "p1")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not _console_problems(proc.stderr)
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", data[16:24]) == (1280, 2000)
    from matplotlib.image import imread

    pixels = imread(str(shot))
    assert pixels.std() > 0.05  # not a blank page

    # the DOM as Chromium built it holds the table, every row, and every figure file exists
    proc = _chromium(["--dump-dom", index.as_uri()], tmp_path / "p2")
    assert not _console_problems(proc.stderr)
    dom = proc.stdout
    assert 'id="results"' in dom and dom.count('class="scenario"') == 3
    srcs = re.findall(r'<img src="([^"]+)"', dom)
    assert len(srcs) == 3 and all((index.parent / s).is_file() for s in srcs)

    # and the self-contained page (figures embedded) loads the same way
    single = tmp_path / "single.html"
    single.write_text(batch_report_html(rows, "raildyn report test", figures=study), encoding="utf-8")
    proc = _chromium(["--dump-dom", single.as_uri()], tmp_path / "p3")
    assert not _console_problems(proc.stderr)
    assert proc.stdout.count('src="data:image/') == 3
    shutil.copy(single, ARTIFACTS / "report.html")


def _batch_rows(n: int = 3) -> list[dict]:
    """Rows as GET /batches/{id}/report builds them: 32-character scenario ids as labels."""
    rows = []
    for i in range(n):
        sc = {"speed_kmh": 100.0 + 50 * i, "track": {"type": "harmonic", "amplitude_mm": 0.5, "frequency_hz": 0.78}}
        rows.append({"scenario_id": f"{i:x}" * 32, "status": "finished", "scenario": sc,
                     "result": _result(SERIES), "error": None})
    return rows


def test_small_creepage_keeps_its_digits():
    rows = _batch_rows(1)
    rows[0]["result"]["validity"]["max_creepage"] = 2e-6
    rows[0]["result"]["models"]["linear"]["creepage"]["max"] = 2.5e-6
    text = " ".join(_parse(batch_report_html(rows, "t")).text)
    assert "2.00e-6" in text and "2.50e-6" in text
    assert "0.00000" not in text


@pytest.mark.slow  # headless Chromium at two widths
@needs_browser
@pytest.mark.parametrize("width", [1280, 1920])
def test_title_and_long_scenario_id_stay_inside_their_cell_and_the_verdict_in_view(width):
    rows = _batch_rows()
    for r in rows:  # a batch's settings: long overrides must not push the verdict out either
        r["scenario"] |= {"duration_s": 20, "sample_rate_hz": 200, "models": ["linear", "nonlinear"],
                          "vehicle": {"k_yb": 3.0e6}}
    page_html = batch_report_html(rows, "layout")
    with browser() as b:
        page = b.new_page(viewport={"width": width, "height": 900})
        page.set_content(page_html)
        cells = page.evaluate("""() => [...document.querySelectorAll('#results tbody tr:first-child')].map(tr => {
            const label = tr.querySelector('td.label'), speed = label.nextElementSibling;
            const id = label.querySelector('code.id'), verdict = tr.querySelector('td.verdict');
            const l = label.getBoundingClientRect(), s = speed.getBoundingClientRect(), i = id.getBoundingClientRect();
            return {text: label.textContent, id: id.textContent, scroll: label.scrollWidth, client: label.clientWidth,
                    labelRight: l.right, idRight: i.right, speedLeft: s.left, speedText: speed.textContent,
                    verdictRight: verdict.getBoundingClientRect().right, page: document.documentElement.clientWidth};
        })""")
    assert len(cells) == 3
    for c in cells:
        assert c["text"].startswith(("100 km/h, harmonic 0.5 mm", "150 km/h", "200 km/h")), c  # the run, not its id
        assert len(c["id"]) == 32
        assert c["scroll"] <= c["client"], c  # the id wraps inside its cell
        assert c["labelRight"] <= c["speedLeft"] + 0.5 and c["idRight"] <= c["labelRight"] + 0.5, c
        assert c["speedText"] in ("100.0", "150.0", "200.0")
        assert c["verdictRight"] <= c["page"], c  # the last column is in view without scrolling
