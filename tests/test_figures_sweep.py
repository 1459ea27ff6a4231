"""The sweep figure (issue 25 item 2): each curve carries its scenarios' numbers, read back from the
figure's lines; invalid runs are ringed and the validity boundary lies between the last valid and the
first invalid point of a curve."""

from __future__ import annotations

import numpy as np
import pytest

from raildyn_core.report.figures_sweep import is_sweep, points, render_sweep, sweep_figure

POINTS = ("centre", "front", "rear")
LIMIT = 0.0015


def _row(v: float, amp: float, lin_acc: float, non_acc: float, creep: float, flange: bool = False) -> dict:
    def model(acc: float, c: float) -> dict:
        # the front point has the peak: the figure takes each model's largest max
        return {"acceleration": {p: {"max": acc * (1.0 if p == "front" else 0.5), "rms": acc / 3} for p in POINTS},
                "creepage": {"max": c}}
    return {"scenario": {"speed_kmh": v, "track": {"type": "harmonic", "amplitude_mm": amp, "frequency_hz": 0.78}},
            "result": {"models": {"linear": model(lin_acc, 0.8 * creep), "nonlinear": model(non_acc, creep)},
                       "validity": {"max_creepage": creep, "creepage_limit": LIMIT, "flange_contact": flange}}}


def _rows() -> list[dict]:
    rows = []
    for v in (100.0, 150.0, 200.0):
        for amp in (1.0, 3.0, 5.0):
            # creepage grows with amplitude and falls with speed: at 100 km/h the 5 mm run is invalid
            creep = 0.00032 * amp * (100.0 / v) ** 2
            rows.append(_row(v, amp, 0.1 * amp + v / 1000, 0.11 * amp + v / 1000, creep))
    rows.append({"scenario": {"speed_kmh": 120.0, "track": {"type": "harmonic", "amplitude_mm": 1.0,
                                                            "frequency_hz": 0.78}}, "result": None})  # queued
    return rows


def _lines(fig) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {ln.get_gid(): (np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata()))
            for ax in fig.axes for ln in ax.get_lines() if ln.get_gid()}


def test_each_curve_carries_its_scenarios_numbers():
    rows = _rows()
    pts = points(rows)
    assert len(pts) == 9 and is_sweep(pts)  # the unfinished row is left out
    lines = _lines(sweep_figure(rows))
    assert len(lines) == 2 * 2 * 2 * 3  # 2 quantities x 2 axes x 2 models x 3 curves
    for r in rows[:9]:
        v, amp = r["scenario"]["speed_kmh"], r["scenario"]["track"]["amplitude_mm"]
        for m in ("linear", "nonlinear"):
            res = r["result"]["models"][m]
            x, y = lines[f"sweep:acc:speed:{m}:{amp:g} mm"]
            assert y[list(x).index(v)] == res["acceleration"]["front"]["max"]
            x, y = lines[f"sweep:creepage:amplitude:{m}:{v:g} km/h"]
            assert y[list(x).index(amp)] == res["creepage"]["max"]
    x, _ = lines["sweep:acc:speed:linear:1 mm"]
    assert list(x) == [100.0, 150.0, 200.0]  # sorted along the axis


def test_invalid_runs_are_ringed_and_the_boundary_is_between_valid_and_invalid():
    rows = _rows()
    fig = sweep_figure(rows)
    ax = fig.axes[2]  # creepage against speed: row 1, column 0 (the axes are laid out row by row)
    assert ax.get_title() == "creepage against speed"
    # at 5 mm: 100 km/h invalid (0.0016 > limit), 150 km/h valid: boundary at 125 km/h
    vlines = sorted(ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_linestyle() == ":")
    assert vlines == [125.0]
    rings = [ln for ln in ax.get_lines() if ln.get_markeredgecolor() == "red" and ln.get_linestyle() == "None"]
    assert sorted(float(y) for ln in rings for y in ln.get_ydata()) == pytest.approx(sorted([0.8 * 0.0016, 0.0016]))
    limit = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--" and ln.get_color() == "red"]
    assert limit and limit[0].get_ydata()[0] == LIMIT
    assert ax.get_ylim()[1] < 10 * LIMIT  # scaled to the data, the limit in view


def test_both_formats_render_and_one_point_is_no_sweep():
    rows = _rows()
    assert render_sweep(rows, "png")[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in render_sweep(rows, "svg")
    assert not is_sweep(points(rows[:1]))
