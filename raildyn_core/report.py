"""Batch report: one self-contained HTML page with the results table and the figures.

The page uses inline CSS only and no JavaScript, so it opens in any browser, offline, from a file or from
``GET /batches/{id}/report``. Figures are embedded as ``data:`` URIs (PNG, or SVG as an image so that the
element ids of several SVGs cannot clash); :func:`write_report` instead writes them next to the page.

A row is one scenario, in either of two shapes:

nested
    ``{"scenario": {...Scenario JSON...}, "result": {...Result JSON...} | None, ...}``
flat
    a row of ``app.table`` (``speed_kmh``, ``track_type``, ``linear_centre_max_ms2``, ...).

Both may also carry: ``label`` (str), ``scenario_id``, ``status``, ``error`` (a failed scenario),
``figures`` (name -> PNG or SVG bytes), ``comfort`` (model -> output of :func:`raildyn_core.comfort.comfort`;
for the nested shape it is also looked up in ``result["models"][model]["comfort"]`` and
``result["comfort"][model]``), ``reference`` (published values to show beside ours, e.g. the paper's
Tables 3 and 4: ``{"label": "paper", "models": {model: {point: {"max": ..., "rms": ...}}}}``) and
``extra`` (column name -> value, shown as additional scenario columns).
"""

from __future__ import annotations

import base64
import html
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import __version__
from .timeseries import MODEL_NAMES, POINTS

MODELS = ("linear", "nonlinear")
POINT_HEADERS = {"centre": "carbody centre", "front": "above front bogie", "rear": "above rear bogie"}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 1rem 1.5rem; color: #1a1a1a; }
h1 { font-size: 1.5rem; margin-bottom: 0.2rem; }
h2 { font-size: 1.2rem; margin-top: 2rem; border-bottom: 1px solid #ccc; }
h3 { font-size: 1rem; margin-bottom: 0.3rem; }
p.meta, p.note { color: #555; font-size: 0.85rem; max-width: 70rem; }
table.results { border-collapse: collapse; font-size: 0.78rem; }
table.results th, table.results td { border: 1px solid #bbb; padding: 0.15rem 0.3rem; text-align: right;
  white-space: nowrap; }
table.results td.text { text-align: left; }
table.results td.label { white-space: normal; min-width: 6rem; max-width: 10rem; overflow-wrap: anywhere;
  word-break: break-all; }
table.results td.verdict { white-space: normal; min-width: 9rem; max-width: 14rem; text-align: left; }
table.results th { background: #eef1f5; text-align: center; white-space: normal; }
div.scroll { overflow-x: auto; }
table.results tbody.scenario { border-top: 2px solid #555; }
tr.compare td { background: #f7f7f7; font-style: italic; }
tr.reference td { color: #444; background: #fbfbf0; }
td.valid { color: #14602b; font-weight: 600; }
td.invalid, td.failed { color: #a0161b; font-weight: 600; }
figure { display: inline-block; margin: 0.5rem 1rem 1rem 0; vertical-align: top; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.8rem; color: #555; }
"""


@dataclass
class _Model:
    acc: dict[str, tuple[float | None, float | None]]
    critical_point: str | None = None
    creepage_max: float | None = None
    flange_contact: bool | None = None
    comfort: dict | None = None
    safety: dict | None = None


@dataclass
class _Row:
    label: str
    speed_kmh: float | None = None
    track_type: str | None = None
    amplitude_mm: float | None = None
    wavelength_m: float | None = None
    frequency_hz: float | None = None
    quality: str | None = None
    status: str | None = None
    error: str | None = None
    models: dict[str, _Model] = field(default_factory=dict)
    max_creepage: float | None = None
    creepage_limit: float | None = None
    linear_valid: bool | None = None
    max_diff_pct: dict[str, float | None] = field(default_factory=dict)
    rms_diff_pct: dict[str, float | None] = field(default_factory=dict)
    comfort_diff_pct: dict | None = None
    reference: dict | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, bytes] = field(default_factory=dict)


def _as_dict(obj: Any) -> Any:
    # pydantic models (Scenario, Result) are accepted as well as their JSON dicts
    return obj.model_dump(mode="json") if hasattr(obj, "model_dump") else obj


def _normalise(raw: dict, index: int) -> _Row:
    raw = _as_dict(raw)
    nested = isinstance(_as_dict(raw.get("scenario")), dict) or isinstance(_as_dict(raw.get("result")), dict)
    row = _from_nested(raw) if nested else _from_flat(raw)
    row.label = str(raw.get("label") or raw.get("scenario_id") or f"scenario {index + 1}")
    row.status = raw.get("status", row.status)
    row.error = raw.get("error") or row.error
    row.reference = raw.get("reference")
    row.extra = dict(raw.get("extra") or {})
    row.figures = dict(raw.get("figures") or {})
    for m, c in (raw.get("comfort") or {}).items():
        if m in row.models:
            row.models[m].comfort = c
    if row.wavelength_m is None and row.frequency_hz and row.speed_kmh:
        row.wavelength_m = row.speed_kmh / 3.6 / row.frequency_hz
    if row.frequency_hz is None and row.wavelength_m and row.speed_kmh:
        row.frequency_hz = row.speed_kmh / 3.6 / row.wavelength_m
    return row


def _from_nested(raw: dict) -> _Row:
    scenario = _as_dict(raw.get("scenario")) or {}
    result = _as_dict(raw.get("result")) or {}
    track = scenario.get("track") or {}
    row = _Row(label="", speed_kmh=scenario.get("speed_kmh"), track_type=track.get("type"),
               amplitude_mm=track.get("amplitude_mm"), wavelength_m=track.get("wavelength_m"),
               frequency_hz=track.get("frequency_hz"), quality=track.get("quality"),
               status="finished" if result else None, creepage_limit=scenario.get("creepage_limit"))
    comfort_top = result.get("comfort") or {}
    for m, mr in (result.get("models") or {}).items():
        acc = mr.get("acceleration") or {}
        row.models[m] = _Model(
            acc={p: ((acc.get(p) or {}).get("max"), (acc.get(p) or {}).get("rms")) for p in POINTS},
            critical_point=mr.get("critical_point"),
            creepage_max=(mr.get("creepage") or {}).get("max"),
            flange_contact=mr.get("flange_contact"),
            comfort=mr.get("comfort") or comfort_top.get(m),
            safety=mr.get("safety"),
        )
    validity = result.get("validity") or {}
    row.max_creepage = validity.get("max_creepage")
    row.creepage_limit = validity.get("creepage_limit", row.creepage_limit)
    row.linear_valid = validity.get("linear_model_valid")
    compare = result.get("compare") or {}
    row.max_diff_pct = dict(compare.get("max_diff_pct") or {})
    row.rms_diff_pct = dict(compare.get("rms_diff_pct") or {})
    row.comfort_diff_pct = compare.get("comfort_diff_pct")
    return row


def _from_flat(raw: dict) -> _Row:
    row = _Row(label="", speed_kmh=raw.get("speed_kmh"), track_type=raw.get("track_type"),
               amplitude_mm=raw.get("amplitude_mm"), wavelength_m=raw.get("wavelength_m"),
               frequency_hz=raw.get("frequency_hz"), quality=raw.get("quality"), status=raw.get("status"),
               max_creepage=raw.get("max_creepage"), linear_valid=raw.get("linear_model_valid"),
               creepage_limit=raw.get("creepage_limit"))
    for m in MODELS:
        acc = {p: (raw.get(f"{m}_{p}_max_ms2"), raw.get(f"{m}_{p}_rms_ms2")) for p in POINTS}
        if any(v is not None for pair in acc.values() for v in pair):
            row.models[m] = _Model(acc=acc, critical_point=raw.get(f"{m}_critical_point"),
                                   creepage_max=raw.get(f"{m}_creepage_max"),
                                   flange_contact=raw.get(f"{m}_flange_contact"))
            if raw.get(f"{m}_y_q_max") is not None:  # the batch table's safety columns (app/table.py)
                row.models[m].safety = {
                    "y_q": {"max": raw.get(f"{m}_y_q_max"), "max_sliding_mean": raw.get(f"{m}_y_q_max_2m")},
                    "sum_y_kn": {"max": raw.get(f"{m}_sum_y_max_kn"), "limit": raw.get(f"{m}_sum_y_limit_kn"),
                                 "max_sliding_mean": raw.get(f"{m}_sum_y_max_2m_kn")},
                    "q_kn": {"min": raw.get(f"{m}_q_min_kn"), "max": raw.get(f"{m}_q_max_kn")},
                    "within_limits": raw.get(f"{m}_safety_within_limits")}
    row.max_diff_pct = {p: raw.get(f"max_diff_pct_{p}") for p in POINTS}
    row.rms_diff_pct = {p: raw.get(f"rms_diff_pct_{p}") for p in POINTS}
    return row


# ---------------------------------------------------------------------------------------------- formatting


def _num(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return html.escape(str(v))


def _pct(v: Any) -> str:
    return "" if v is None else f"{float(v):+.1f} %"


def _creep(v: Any) -> str:
    """Creepage to 3 significant digits; below 1e-4 in powers of ten (2e-6 is 2.00e-6, not 0.00000)."""
    if v is None or not math.isfinite(float(v)):
        return ""
    v = float(v)
    if v == 0 or abs(v) >= 1e-4:
        return f"{v:.3g}" if abs(v) < 1 else f"{v:.3f}"
    mantissa, exponent = f"{v:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _esc(v: Any) -> str:
    return "" if v is None else html.escape(str(v))


def _track_text(r: _Row) -> str:
    if r.track_type == "random" and r.quality:
        return f"random {r.quality}"
    return r.track_type or ""


def _excitation_text(r: _Row) -> str:
    parts = []
    if r.wavelength_m:
        parts.append(f"&Lambda; = {r.wavelength_m:.2f} m")
    if r.frequency_hz:
        parts.append(f"f = {r.frequency_hz:.2f} Hz")
    return "<br>".join(parts)


def _verdict(r: _Row) -> tuple[str, str]:
    """(css class, text) of the row's verdict."""
    if r.error or r.status == "failed":
        return "failed", "failed: " + html.escape(r.error or "no reason given")
    if r.linear_valid is None:
        return "", html.escape(r.status or "no result")
    limit = f" {r.creepage_limit:g}" if r.creepage_limit else ""
    flange = any(m.flange_contact for m in r.models.values())
    if r.linear_valid:
        text = f"linear model valid (creepage {_creep(r.max_creepage)} &lt; limit{limit})"
        cls = "valid"
    else:
        text = f"linear model NOT valid (creepage {_creep(r.max_creepage)} &ge; limit{limit})"
        cls = "invalid"
    if flange:
        text += "; flange contact"
    return cls, text


def _figure_src_embedded(data: bytes) -> str:
    mime = "image/png" if data[:8] == PNG_SIGNATURE else "image/svg+xml"
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _figure_ext(data: bytes) -> str:
    return "png" if data[:8] == PNG_SIGNATURE else "svg"


# ---------------------------------------------------------------------------------------------- page


def _table(rows: list[_Row]) -> str:
    extra_cols: list[str] = []
    for r in rows:
        extra_cols += [k for k in r.extra if k not in extra_cols]
    head1 = ['<th rowspan="2">#</th>', '<th rowspan="2">scenario</th>', '<th rowspan="2">speed<br>(km/h)</th>',
             '<th rowspan="2">track</th>', '<th rowspan="2">amplitude<br>&zeta;<sub>0</sub> (mm)</th>',
             '<th rowspan="2">excitation</th>']
    head1 += [f'<th rowspan="2">{_esc(k)}</th>' for k in extra_cols]
    head1 += ['<th rowspan="2">model</th>']
    head1 += [f'<th colspan="2">{POINT_HEADERS[p]} (m/s<sup>2</sup>)</th>' for p in POINTS]
    head1 += ['<th rowspan="2">critical<br>point</th>', '<th rowspan="2">max<br>creepage</th>']
    head1 += ['<th rowspan="2">verdict</th>']
    head2 = ["<th>max</th><th>rms</th>" for _ in POINTS]
    out = ['<div class="scroll">', '<table class="results" id="results">', "<thead>", "<tr>" + "".join(head1) + "</tr>",
           "<tr>" + "".join(head2) + "</tr>", "</thead>"]
    for i, r in enumerate(rows):
        lines = _row_lines(r)
        n = max(len(lines), 1)
        cls, verdict = _verdict(r)
        lead = [f'<td rowspan="{n}">{i + 1}</td>', f'<td rowspan="{n}" class="text label">{_esc(r.label)}</td>',
                f'<td rowspan="{n}">{_num(r.speed_kmh, 1)}</td>',
                f'<td rowspan="{n}" class="text">{_esc(_track_text(r))}</td>',
                f'<td rowspan="{n}">{_num(r.amplitude_mm, 2)}</td>',
                f'<td rowspan="{n}" class="text">{_excitation_text(r)}</td>']
        lead += [f'<td rowspan="{n}" class="text">{_num(r.extra.get(k))}</td>' for k in extra_cols]
        tail = f'<td rowspan="{n}" class="verdict {cls}">{verdict}</td>'
        out.append('<tbody class="scenario">')
        if not lines:
            width = 1 + 2 * len(POINTS) + 2
            lines = [("", f'<td colspan="{width}" class="text">no result</td>')]
        for k, (tr_class, cells) in enumerate(lines):
            attr = f' class="{tr_class}"' if tr_class else ""
            out.append(f"<tr{attr}>" + ("".join(lead) if k == 0 else "") + cells + (tail if k == 0 else "") + "</tr>")
        out.append("</tbody>")
    out += ["</table>", "</div>"]
    return "\n".join(out)


def _row_lines(r: _Row) -> list[tuple[str, str]]:
    """(tr class, cells) for each model, the paper's reference values and the compare line."""
    lines = []
    ref_models = (r.reference or {}).get("models") or {}
    ref_label = (r.reference or {}).get("label", "reference")
    for m in [m for m in MODELS if m in r.models] + [m for m in r.models if m not in MODELS]:
        mr = r.models[m]
        cells = [f'<td class="text">{_esc(MODEL_NAMES.get(m, m))}</td>']
        for p in POINTS:
            mx, rms = mr.acc.get(p, (None, None))
            cells += [f"<td>{_num(mx)}</td>", f"<td>{_num(rms)}</td>"]
        cells += [f'<td class="text">{_esc(mr.critical_point)}</td>', f"<td>{_creep(mr.creepage_max)}</td>"]
        lines.append(("", "".join(cells)))
        if m in ref_models:
            lines.append(("reference", _reference_cells(f"{ref_label} ({MODEL_NAMES.get(m, m)})",
                                                        ref_models[m])))
    if any(v is not None for v in list(r.max_diff_pct.values()) + list(r.rms_diff_pct.values())):
        cells = ['<td class="text">&Delta; %</td>']
        for p in POINTS:
            cells += [f"<td>{_pct(r.max_diff_pct.get(p))}</td>", f"<td>{_pct(r.rms_diff_pct.get(p))}</td>"]
        cells += ["<td></td>", "<td></td>"]
        lines.append(("compare", "".join(cells)))
    return lines


def _reference_cells(label: str, values: dict) -> str:
    cells = [f'<td class="text">{_esc(label)}</td>']
    for p in POINTS:
        v = values.get(p) or {}
        cells += [f"<td>{_num(v.get('max'))}</td>", f"<td>{_num(v.get('rms'))}</td>"]
    cells += ["<td></td>", "<td></td>"]
    return "".join(cells)


def _comfort_table(rows: list[_Row]) -> str:
    """Ride comfort per scenario and model; empty string when no row carries comfort values."""
    if not any(m.comfort for r in rows for m in r.models.values()):
        return ""
    head1 = ['<th rowspan="2">#</th>', '<th rowspan="2">scenario</th>', '<th rowspan="2">model</th>',
             '<th colspan="3">Sperling W<sub>z</sub>, lateral (-)</th>',
             '<th colspan="3">EN 12299 C<sub>Cy</sub> P95 (m/s<sup>2</sup>)</th>',
             '<th colspan="3">EN 12299 C<sub>Cy</sub> max (m/s<sup>2</sup>)</th>',
             '<th rowspan="2">5 s<br>windows</th>']
    head2 = [f"<th>{POINT_HEADERS[p]}</th>" for p in POINTS] * 3
    out = ['<div class="scroll">', '<table class="results" id="comfort">', "<thead>",
           "<tr>" + "".join(head1) + "</tr>", "<tr>" + "".join(head2) + "</tr>", "</thead>", "<tbody>"]
    for i, r in enumerate(rows):
        for m, mr in r.models.items():
            if not mr.comfort:
                continue
            c = mr.comfort
            cells = [f"<td>{i + 1}</td>", f'<td class="text label">{_esc(r.label)}</td>',
                     f'<td class="text">{_esc(MODEL_NAMES.get(m, m))}</td>']
            for key, digits in (("sperling_wz", 2), ("en12299_cc_y_p95_ms2", 4), ("en12299_cc_y_max_ms2", 4)):
                cells += [f"<td>{_num((c.get(p) or {}).get(key), digits)}</td>" for p in POINTS]
            cells.append(f"<td>{_num((c.get('centre') or {}).get('en12299_n_windows'))}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        d = r.comfort_diff_pct or {}
        if d:
            cells = [f"<td>{i + 1}</td>", f'<td class="text label">{_esc(r.label)}</td>',
                     '<td class="text">&Delta; %</td>']
            for key in ("sperling_wz_diff_pct", "en12299_cc_y_p95_diff_pct"):
                cells += [f"<td>{_pct((d.get(key) or {}).get(p))}</td>" for p in POINTS]
            cells += ["<td></td>"] * 4
            out.append('<tr class="compare">' + "".join(cells) + "</tr>")
    out += ["</tbody>", "</table>", "</div>",
            '<p class="note">Sperling W<sub>z</sub>: lateral ride index from the FFT spectrum, weighting B(f) of '
            "Garg &amp; Dukkipati (1984), 0.5-30 Hz (1 just noticeable, 2.5 more pronounced but not unpleasant, "
            "4 extremely unpleasant). EN 12299 C<sub>Cy</sub>: r.m.s. of the W<sub>d</sub>-weighted lateral "
            "acceleration over consecutive 5 s windows; P95 is the quantity a<sub>YP95</sub> of the mean "
            "comfort N<sub>MV</sub>, here over the windows of the evaluated run.</p>"]
    return "\n".join(out)


def _safety_table(rows: list[_Row]) -> str:
    """Wheel-rail forces against EN 14363 per scenario and model; empty string when no row has them."""
    if not any(m.safety for r in rows for m in r.models.values()):
        return ""
    head = ["#", "scenario", "model", "Y/Q max", "Y/Q 2 m mean", "&Sigma;Y max, kN", "&Sigma;Y 2 m mean, kN",
            "&Sigma;Y limit, kN", "Q min, kN", "Q max, kN", "within limits"]
    out = ['<div class="scroll">', '<table class="results" id="safety">', "<thead><tr>",
           "".join(f"<th>{h}</th>" for h in head), "</tr></thead>", "<tbody>"]
    for i, r in enumerate(rows):
        for m, mr in r.models.items():
            s = mr.safety
            if not s:
                continue
            yq, sy, q = s.get("y_q") or {}, s.get("sum_y_kn") or {}, s.get("q_kn") or {}
            ok = s.get("within_limits")
            cells = [f"<td>{i + 1}</td>", f'<td class="text label">{_esc(r.label)}</td>',
                     f'<td class="text">{_esc(MODEL_NAMES.get(m, m))}</td>',
                     f"<td>{_num(yq.get('max'), 3)}</td>", f"<td>{_num(yq.get('max_sliding_mean'), 3)}</td>",
                     f"<td>{_num(sy.get('max'), 2)}</td>", f"<td>{_num(sy.get('max_sliding_mean'), 2)}</td>",
                     f"<td>{_num(sy.get('limit'), 1)}</td>", f"<td>{_num(q.get('min'), 1)}</td>",
                     f"<td>{_num(q.get('max'), 1)}</td>",
                     f'<td class="text">{"" if ok is None else ("yes" if ok else "NO")}</td>']
            out.append("<tr>" + "".join(cells) + "</tr>")
    out += ["</tbody>", "</table>", "</div>",
            '<p class="note">Y, Q: lateral and vertical force of the rail on each wheel; &Sigma;Y = Y<sub>right</sub> '
            "+ Y<sub>left</sub>, the track shift force of a wheelset. Limits of EN 14363: Y/Q &le; 0.8 (derailment "
            "quotient) and &Sigma;Y &le; 10 + 2Q<sub>0</sub>/3 kN (2Q<sub>0</sub> the static axle load in kN), "
            "both on the 2 m sliding mean, which is what &ldquo;within limits&rdquo; checks; max is the largest raw "
            "sample. The linear model has no flange force.</p>"]
    return "\n".join(out)


#: statistics of an ensemble shown in the report, with their labels (keys of ``ensemble.STATISTICS``)
_ENSEMBLE_ROWS = (*((f"acceleration_rms.{p}", f"RMS acc. {POINT_HEADERS[p]}, m/s<sup>2</sup>") for p in POINTS),
                  *((f"acceleration_max.{p}", f"max acc. {POINT_HEADERS[p]}, m/s<sup>2</sup>") for p in POINTS),
                  ("creepage_max", "max creepage"),
                  *((f"sperling_wz.{p}", f"Sperling W<sub>z</sub> {POINT_HEADERS[p]}") for p in POINTS))


def _stat_cells(st: dict | None, fmt: Any) -> list[str]:
    if not st or st.get("mean") is None:
        return ["<td></td>"] * 3
    ci, pr = st.get("ci95_mean"), st.get("p2_5_p97_5")
    return [f"<td>{fmt(st['mean'])} &plusmn; {fmt(st['sd']) if st.get('sd') is not None else ''}</td>",
            f"<td>{fmt(ci[0])} &ndash; {fmt(ci[1])}</td>" if ci else "<td></td>",
            f"<td>{fmt(pr[0])} &ndash; {fmt(pr[1])}</td>" if pr else "<td></td>"]


def _ensemble_section(rows: list[dict]) -> str:
    """Statistics of the ensembles (scenarios differing only in the random-track seed) among nested rows,
    with the linear model's exact spectral expectation and its acceleration PSD, modes marked."""
    from .ensemble import ensembles
    from .figures import render_spectral_psd

    pairs = [(_as_dict(r).get("scenario"), _as_dict(r).get("result")) for r in rows]
    if not any(isinstance(s, dict) for s, _ in pairs):
        return ""
    groups = ensembles([(s if isinstance(s, dict) else None, res if isinstance(res, dict) else None)
                        for s, res in pairs])
    out = []
    for k, g in enumerate(groups):
        sc, spec = g["scenario"], g.get("spectral")
        tr = sc.get("track", {})
        band = tr.get("wavelength_band_m")
        out.append(f"<h3>Ensemble {k + 1}: {_num(sc.get('speed_kmh'), 0)} km/h, random {_esc(tr.get('quality'))}, "
                   f"scaling {_esc(tr.get('scaling', 'paper'))}, band {_esc(band)} m, {g['n']} seeds"
                   + (f" ({g['n_missing']} not finished)" if g["n_missing"] else "") + "</h3>")
        models = [m for m in MODELS if m in g["models"]]
        head = ["<th rowspan=2>statistic</th>", "<th rowspan=2>spectral (linear, exact)</th>"]
        head += [f"<th colspan=3>{MODEL_NAMES[m]}</th>" for m in models]
        if g["difference_pct"]:
            head.append("<th colspan=3>&Delta; % per seed</th>")
        sub = "<th>mean &plusmn; sd</th><th>95 % CI of mean</th><th>2.5&ndash;97.5 % of runs</th>"
        ncols = len(models) + (1 if g["difference_pct"] else 0)
        lines = ['<div class="scroll"><table class="results">', "<thead><tr>" + "".join(head) + "</tr>",
                 "<tr>" + sub * ncols + "</tr></thead><tbody>"]
        for key, label in _ENSEMBLE_ROWS:
            fmt = _creep if key.startswith("creepage") else (lambda v: _num(v, 3)) if "sperling" in key else _num
            exact = ""
            if spec is not None:
                name, _, point = key.partition(".")
                if name == "acceleration_rms":
                    exact = _num(spec["acceleration_rms"][point])
                elif name == "sperling_wz":
                    exact = _num(spec["sperling_wz"][point], 3)
            cells = [f'<td class="text">{label}</td>', f"<td>{exact}</td>"]
            for m in models:
                cells += _stat_cells(g["models"][m].get(key), fmt)
            if g["difference_pct"]:
                cells += _stat_cells(g["difference_pct"].get(key), lambda v: f"{float(v):+.1f}")
            lines.append("<tr>" + "".join(cells) + "</tr>")
        lines += ["</tbody></table></div>"]
        out += lines
        if spec is not None:
            out.append(f'<p class="note">Spectral: the linear model\'s exact stationary response to the ORE B176 '
                       f"PSD over the band, K = {spec['K']:.4g} ({_esc(spec['K_method'])}); probability that the "
                       f"creepage exceeds the limit over the run (Rice): {spec['exceedance_probability']:.3g}. "
                       f"Spectral call: {spec['wall_time_s'] * 1e3:.0f} ms.</p>")
            try:
                from .analysis.stochastic import stochastic

                png = render_spectral_psd(stochastic({**sc, "track": {**tr, "seed": 0}}), "png",
                                          title=f"{_num(sc.get('speed_kmh'), 0)} km/h, {tr.get('quality')}")
                out.append(f'<figure><img src="{_figure_src_embedded(png)}" alt="spectral acceleration PSD">'
                           "<figcaption>exact acceleration PSD, carbody modes marked</figcaption></figure>")
            except (ValueError, KeyError):
                pass
    if not out:
        return ""
    return "\n".join(["<h2>Ensembles (random-track seeds)</h2>", *out,
                       '<p class="note">mean &plusmn; sample standard deviation over the seeds; 95 % CI of mean: '
                       "Student's t interval (how well the runs fix the expected value); 2.5&ndash;97.5 %: "
                       "percentiles of the single runs (where one more run would fall). &Delta; %: "
                       "(linear &minus; non-linear) / non-linear &times; 100 per seed, then its statistics.</p>"])


def _figures_html(title: str, figures: dict[str, bytes], src: dict[str, str]) -> str:
    items = []
    for name in figures:
        items.append(f'<figure><img src="{html.escape(src[name], quote=True)}" alt="{_esc(title)}: {_esc(name)}">'
                     f"<figcaption>{_esc(name)}</figcaption></figure>")
    return "\n".join(items)


def _page(rows: list[dict], title: str, figures: dict[str, bytes] | None,
          src_of: dict[tuple[int, str], str]) -> str:
    norm = [_normalise(r, i) for i, r in enumerate(rows)]
    n_failed = sum(1 for r in norm if r.error or r.status == "failed")
    n_valid = sum(1 for r in norm if r.linear_valid)
    n_checked = sum(1 for r in norm if r.linear_valid is not None)
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        '<link rel="icon" href="data:,">',  # no favicon request, so no failed load in the console
        f"<title>{_esc(title)}</title>", f"<style>{_CSS}</style>", "</head>", "<body>",
        f"<h1>{_esc(title)}</h1>",
        f'<p class="meta">{len(norm)} scenarios, {n_failed} failed; linear model valid in {n_valid} of '
        f"{n_checked} checked. raildyn {__version__}.</p>",
        "<h2>Results</h2>",
        _table(norm),
        '<p class="note">Accelerations: carbody lateral acceleration at the reference points, m/s<sup>2</sup>; '
        "max is the steady-state amplitude for harmonic excitation. Creepage: "
        "&radic;(&nu;<sub>x</sub><sup>2</sup> + &nu;<sub>y</sub><sup>2</sup>), the largest of any contact; the "
        "linear model is taken as valid while it stays below the limit. Models: linear = Kalker's linear creep "
        "theory, non-linear = Polach's creep forces with load transfer and flange contact. &Delta; %: (linear "
        "&minus; non-linear) / non-linear &times; 100.</p>",
    ]
    comfort_table = _comfort_table(norm)
    if comfort_table:
        parts += ["<h2>Ride comfort</h2>", comfort_table]
    safety_table = _safety_table(norm)
    if safety_table:
        parts += ["<h2>Running safety (EN 14363)</h2>", safety_table]
    ensemble_html = _ensemble_section(rows)
    if ensemble_html:
        parts.append(ensemble_html)
    if figures:
        parts += ["<h2>Figures</h2>", _figures_html(title, figures, {k: src_of[(-1, k)] for k in figures})]
    for i, r in enumerate(norm):
        if r.figures:
            parts += [f"<h3>{i + 1}. {_esc(r.label)}</h3>",
                      _figures_html(r.label, r.figures, {k: src_of[(i, k)] for k in r.figures})]
    parts += ["</body>", "</html>", ""]
    return "\n".join(parts)


def _figure_sets(rows: list[dict], figures: dict[str, bytes] | None) -> dict[tuple[int, str], bytes]:
    out = {(-1, k): v for k, v in (figures or {}).items()}
    for i, r in enumerate(rows):
        for k, v in (_as_dict(r).get("figures") or {}).items():
            out[(i, k)] = v
    return out


def batch_report_html(rows: list[dict], title: str, figures: dict[str, bytes] | None = None) -> str:
    """A self-contained HTML report of a batch: results table and figures.

    Parameters
    ----------
    rows : list of dict
        One per scenario, nested or flat (see the module docstring); may carry ``figures``.
    title : str
        Page title (name the batch or the study).
    figures : dict of str to bytes, optional
        Study-level figures (name -> PNG or SVG bytes), shown before the per-scenario ones.

    Returns
    -------
    str
        The HTML document; figures are embedded as base64 ``data:`` URIs.
    """
    src = {key: _figure_src_embedded(data) for key, data in _figure_sets(rows, figures).items()}
    return _page(rows, title, figures, src)


_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def write_report(directory: str | Path, rows: list[dict], title: str,
                 figures: dict[str, bytes] | None = None) -> Path:
    """Write the report to a folder: ``index.html`` and the figure files under ``figures/``.

    The page links to the files (so the folder is the unit to copy or publish); it is otherwise the page of
    :func:`batch_report_html`.

    Parameters
    ----------
    directory : str or Path
        Output folder, created if needed.
    rows, title, figures
        As for :func:`batch_report_html`.

    Returns
    -------
    Path
        Path of ``index.html``.
    """
    out = Path(directory)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    src: dict[tuple[int, str], str] = {}
    used: set[str] = set()
    for (i, name), data in _figure_sets(rows, figures).items():
        stem = _SAFE.sub("_", name if i < 0 else f"{i + 1:03d}_{name}").strip("_") or "figure"
        fname, k = f"{stem}.{_figure_ext(data)}", 1
        while fname in used:  # two names that sanitise alike must not overwrite each other
            k += 1
            fname = f"{stem}_{k}.{_figure_ext(data)}"
        used.add(fname)
        (fig_dir / fname).write_bytes(data)
        src[(i, name)] = f"figures/{fname}"
    index = out / "index.html"
    index.write_text(_page(rows, title, figures, src), encoding="utf-8")
    return index
