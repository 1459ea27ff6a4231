"""The results table: one flat row per scenario, for a batch's JSON and CSV and for ``raildyn submit``.

Columns are fixed (``COLUMNS``) so every row of every batch has the same header; a value that does not
apply (a model not run, a field of another track type) is empty.
"""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np

from raildyn_core.post.timeseries import POINTS
from raildyn_core.verdict import verdict_of
from service.storage.records import FailureKind
from service.storage.series import csv_header

MODELS = ("linear", "nonlinear")

#: (name, type, description) of every column, in order.
COLUMNS: list[tuple[str, type, str]] = [
    ("index", int, "position in the batch, from 0"),
    ("scenario_id", str, "scenario id"),
    ("status", str, "queued, started, finished, failed, or deleted"),
    ("speed_kmh", float, "vehicle speed, km/h"),
    ("track_type", str, "harmonic, isolated, random or measured"),
    ("amplitude_mm", float, "harmonic or isolated amplitude zeta_0, mm"),
    ("wavelength_m", float, "harmonic wavelength Lambda, m"),
    ("frequency_hz", float, "harmonic excitation frequency V / Lambda, Hz"),
    ("quality", str, "random track quality, QN1 or QN2; a measured track's UIC 518 class at the speed"),
    ("duration_s", float, "simulated time, s"),
]
for _m in MODELS:
    for _p in POINTS:
        COLUMNS += [(f"{_m}_{_p}_max_ms2", float, f"{_m} model, max |lateral acceleration| {_p}, m/s^2"),
                    (f"{_m}_{_p}_rms_ms2", float, f"{_m} model, RMS lateral acceleration {_p}, m/s^2")]
    COLUMNS += [(f"{_m}_critical_point", str, f"{_m} model, point of the highest max acceleration"),
                (f"{_m}_creepage_max", float, f"{_m} model, largest creepage, -"),
                (f"{_m}_flange_contact", bool, f"{_m} model, any wheelset beyond half the clearance"),
                # EN 14363 running safety (raildyn_core/post/safety.py): raw maxima and 2 m sliding means
                (f"{_m}_y_q_max", float, f"{_m} model, largest Y/Q of any wheel, raw, -"),
                (f"{_m}_y_q_max_2m", float, f"{_m} model, largest 2 m sliding mean of Y/Q (limit 0.8), -"),
                (f"{_m}_sum_y_max_kn", float, f"{_m} model, largest track shift force sum Y, raw, kN"),
                (f"{_m}_sum_y_max_2m_kn", float, f"{_m} model, largest 2 m sliding mean of sum Y, kN"),
                (f"{_m}_sum_y_limit_kn", float, f"{_m} model, EN 14363 limit 10 + 2 Q0 / 3, kN"),
                (f"{_m}_q_min_kn", float, f"{_m} model, smallest wheel load Q, raw, kN"),
                (f"{_m}_q_max_kn", float, f"{_m} model, largest wheel load Q, raw, kN"),
                (f"{_m}_safety_within_limits", bool, f"{_m} model, 2 m sliding means within the EN 14363 limits")]
COLUMNS += [("max_creepage", float, "largest creepage of the validity check, -"),
            ("creepage_limit", float, "the scenario's creepage limit of the validity check, -"),
            ("flange_contact", bool, "flange contact in the run the validity check judges (the non-linear one "
                                     "when it ran)"),
            ("linear_model_valid", bool, "max_creepage below creepage_limit and no flange_contact "
                                         "(raildyn_core.post.statistics.linear_model_valid)"),
            ("fidelity_used", str, 'models ["auto"]: the model whose result to use, linear or nonlinear')]
for _p in POINTS:
    COLUMNS += [(f"max_diff_pct_{_p}", float, f"(linear - nonlinear) / nonlinear max acceleration {_p}, %"),
                (f"rms_diff_pct_{_p}", float, f"(linear - nonlinear) / nonlinear RMS acceleration {_p}, %")]
COLUMNS += [("error", str, "reason of a failure"),
            ("failure_kind", FailureKind, "what made the run fail (FailureKind); empty when not known")]

COLUMN_NAMES = [c[0] for c in COLUMNS]


def row(index: int, scenario_id: str, status: str, scenario: dict | None, result: dict | None,
        error: str | None = None, duration_s: float | None = None, failure_kind: str | None = None) -> dict[str, Any]:
    """One table row from a scenario (as JSON) and its result document (None until finished)."""
    r: dict[str, Any] = dict.fromkeys(COLUMN_NAMES)
    r.update(index=index, scenario_id=scenario_id, status=status, error=error,
             failure_kind=None if failure_kind is None else str(failure_kind))
    if scenario:
        track = scenario.get("track", {})
        r.update(speed_kmh=scenario.get("speed_kmh"), track_type=track.get("type"),
                 amplitude_mm=track.get("amplitude_mm"), wavelength_m=track.get("wavelength_m"),
                 frequency_hz=track.get("frequency_hz"), quality=track.get("quality"))
        v_ms = (scenario.get("speed_kmh") or 0) / 3.6
        if r["frequency_hz"] is None and r["wavelength_m"]:
            r["frequency_hz"] = v_ms / r["wavelength_m"]
        elif r["wavelength_m"] is None and r["frequency_hz"]:
            r["wavelength_m"] = v_ms / r["frequency_hz"]
    r["duration_s"] = duration_s
    if result:
        r["duration_s"] = result.get("duration_s", duration_s)
        if result.get("track_quality"):  # a measured track: its class at this speed
            r["quality"] = result["track_quality"]["quality"]
        for m, mr in result.get("models", {}).items():
            for p in POINTS:
                acc = mr.get("acceleration", {}).get(p, {})
                r[f"{m}_{p}_max_ms2"], r[f"{m}_{p}_rms_ms2"] = acc.get("max"), acc.get("rms")
            r[f"{m}_critical_point"] = mr.get("critical_point")
            r[f"{m}_creepage_max"] = mr.get("creepage", {}).get("max")
            r[f"{m}_flange_contact"] = mr.get("flange_contact")
            s = mr.get("safety") or {}
            yq, sy, q = s.get("y_q") or {}, s.get("sum_y_kn") or {}, s.get("q_kn") or {}
            r.update({f"{m}_y_q_max": yq.get("max"), f"{m}_y_q_max_2m": yq.get("max_sliding_mean"),
                      f"{m}_sum_y_max_kn": sy.get("max"), f"{m}_sum_y_max_2m_kn": sy.get("max_sliding_mean"),
                      f"{m}_sum_y_limit_kn": sy.get("limit"), f"{m}_q_min_kn": q.get("min"),
                      f"{m}_q_max_kn": q.get("max"), f"{m}_safety_within_limits": s.get("within_limits")})
        validity = result.get("validity") or {}
        r.update(max_creepage=validity.get("max_creepage"), creepage_limit=validity.get("creepage_limit"),
                 flange_contact=validity.get("flange_contact"), linear_model_valid=verdict_of(validity))
        r["fidelity_used"] = (result.get("fidelity") or {}).get("used")
        compare = result.get("compare") or {}
        for p in POINTS:
            r[f"max_diff_pct_{p}"] = (compare.get("max_diff_pct") or {}).get(p)
            r[f"rms_diff_pct_{p}"] = (compare.get("rms_diff_pct") or {}).get(p)
    return r


def to_csv(rows: list[dict[str, Any]]) -> str:
    """Rows as CSV with the fixed header; empty cells for None."""
    return csv_header(COLUMN_NAMES) + csv_rows(rows)


def columns_csv(columns: dict[str, np.ndarray]) -> str:
    """Numeric columns of equal length (a time series) as CSV with a header row, 9 significant digits.

    The one other CSV of the service besides the results table; numpy writes the body, since a
    300 s run has over a million rows."""
    body = csv_header(list(columns))
    if len(next(iter(columns.values()), [])):
        buf = io.StringIO()
        np.savetxt(buf, np.column_stack(list(columns.values())), fmt="%.9g", delimiter=",")
        body += buf.getvalue()
    return body


def csv_rows(rows: list[dict[str, Any]]) -> str:
    """Rows as CSV lines without the header, for a table streamed in chunks."""
    buf = io.StringIO()
    csv.DictWriter(buf, fieldnames=COLUMN_NAMES, extrasaction="ignore", lineterminator="\n").writerows(rows)
    return buf.getvalue()
