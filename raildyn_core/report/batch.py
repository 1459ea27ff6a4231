"""Batch report: one self-contained HTML page with the results table and the figures.

The page uses inline CSS only and no JavaScript, so it opens in any browser, offline, from a file or from
``GET /batches/{id}/report``. The markup is in the jinja2 templates of ``templates/`` (autoescape on, so every
text a row brings is escaped by the engine); this module and ``report_rows``/``report_ensemble`` prepare
the data. Figures are embedded as ``data:`` URIs (PNG, or SVG as an image so that the
element ids of several SVGs cannot clash); :func:`write_report` instead writes them next to the page.

A row is one scenario, in either of two shapes:

nested
    ``{"scenario": {...Scenario JSON...}, "result": {...Result JSON...} | None, ...}``
flat
    a row of ``app.table`` (``speed_kmh``, ``track_type``, ``linear_centre_max_ms2``, ...).

Both may also carry: ``label`` (str), ``scenario_id``, ``status``, ``error`` (a failed scenario),
``figures`` (name -> PNG or SVG bytes), ``comfort`` (model -> output of :func:`raildyn_core.post.comfort.comfort`;
for the nested shape it is also looked up in ``result["models"][model]["comfort"]`` and
``result["comfort"][model]``), ``reference`` (published values to show beside ours, e.g. the paper's
Tables 3 and 4: ``{"label": "paper", "models": {model: {point: {"max": ..., "rms": ...}}}}``) and
``extra`` (column name -> value, shown as additional scenario columns).
"""

from __future__ import annotations

import base64
import re
from functools import cache
from pathlib import Path

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

from raildyn_core import __version__
from raildyn_core.post.timeseries import MODEL_NAMES, POINTS
from raildyn_core.report.ensemble import ensemble_groups
from raildyn_core.report.rows import as_dict, creep, normalise, num, pct

POINT_HEADERS = {"centre": "carbody centre", "front": "above front bogie", "rear": "above rear bogie"}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: the page's template in the package folder ``templates``
TEMPLATE = "report.html"


def _figure_src_embedded(data: bytes) -> str:
    mime = "image/png" if data[:8] == PNG_SIGNATURE else "image/svg+xml"
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _figure_ext(data: bytes) -> str:
    return "png" if data[:8] == PNG_SIGNATURE else "svg"


@cache
def environment() -> Environment:
    """The templates' environment: autoescape on, None shown as nothing, an unknown name an error."""
    env = Environment(loader=PackageLoader("raildyn_core", "templates"), autoescape=select_autoescape(["html"]),
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                      finalize=lambda v: "" if v is None else v)
    env.filters.update(num=num, pct=pct, creep=creep, data_uri=_figure_src_embedded)
    return env


def _page(rows: list[dict], title: str, figures: dict[str, bytes] | None,
          src_of: dict[tuple[int, str], str]) -> str:
    norm = [normalise(r, i) for i, r in enumerate(rows)]
    extra_columns: list[str] = []
    for r in norm:
        extra_columns += [k for k in r.extra if k not in extra_columns]
    models = [m for r in norm for m in r.models.values()]
    return environment().get_template(TEMPLATE).render(
        title=title, version=__version__, rows=norm, points=POINTS, point_headers=POINT_HEADERS,
        model_names=MODEL_NAMES, extra_columns=extra_columns,
        n_failed=sum(1 for r in norm if r.failed), n_valid=sum(1 for r in norm if r.linear_valid),
        n_checked=sum(1 for r in norm if r.linear_valid is not None),
        has_comfort=any(m.comfort for m in models), has_safety=any(m.safety for m in models),
        ensembles=ensemble_groups(rows),
        study_figures=[(k, src_of[(-1, k)]) for k in figures or {}],
        row_figures=[[(k, src_of[(i, k)]) for k in r.figures] for i, r in enumerate(norm)])


def _figure_sets(rows: list[dict], figures: dict[str, bytes] | None) -> dict[tuple[int, str], bytes]:
    out = {(-1, k): v for k, v in (figures or {}).items()}
    for i, r in enumerate(rows):
        for k, v in (as_dict(r).get("figures") or {}).items():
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
