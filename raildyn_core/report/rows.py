"""The report's rows: each input row, nested or flat (see ``report``), brought to one shape.

Also the number formats the report's templates use as filters; they return plain text, which the
template engine escapes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from raildyn_core.post.timeseries import MODEL_NAMES, POINTS
from raildyn_core.verdict import invalid_reasons, verdict_of

MODELS = ("linear", "nonlinear")


@dataclass
class Model:
    """One model's figures in one row."""

    acc: dict[str, tuple[float | None, float | None]]
    critical_point: str | None = None
    creepage_max: float | None = None
    flange_contact: bool | None = None
    comfort: dict | None = None
    safety: dict | None = None


@dataclass
class Line:
    """One line of a scenario in the results table: a model, the reference values of one, or the
    difference between the models (``kind`` "", "reference", "compare"); ``cells`` max, rms per point."""

    kind: str
    label: str
    cells: list[str]
    critical_point: str | None = None
    creepage: str = ""


@dataclass
class Row:
    label: str
    speed_kmh: float | None = None
    track_type: str | None = None
    amplitude_mm: float | None = None
    wavelength_m: float | None = None
    frequency_hz: float | None = None
    quality: str | None = None
    status: str | None = None
    error: str | None = None
    models: dict[str, Model] = field(default_factory=dict)
    max_creepage: float | None = None
    creepage_limit: float | None = None
    linear_valid: bool | None = None
    #: flange contact in the run the verdict judges (the validity block's; the non-linear run when it ran)
    judged_flange_contact: bool | None = None
    max_diff_pct: dict[str, float | None] = field(default_factory=dict)
    rms_diff_pct: dict[str, float | None] = field(default_factory=dict)
    comfort_diff_pct: dict | None = None
    reference: dict | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, bytes] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        return bool(self.error) or self.status == "failed"

    @property
    def flange_contact(self) -> bool:
        return any(m.flange_contact for m in self.models.values())

    @property
    def verdict_reasons(self) -> list[str]:
        """What fails the rule (``verdict.invalid_reasons``): "creepage", "flange", both, or nothing."""
        if self.linear_valid is None or self.max_creepage is None or self.creepage_limit is None:
            return []
        return invalid_reasons(self.max_creepage, self.creepage_limit, bool(self.judged_flange_contact))

    @property
    def verdict_class(self) -> str:
        if self.failed:
            return "failed"
        if self.linear_valid is None:
            return ""
        return "valid" if self.linear_valid else "invalid"

    @property
    def track_text(self) -> str:
        if self.track_type == "random" and self.quality:
            return f"random {self.quality}"
        return self.track_type or ""

    def lines(self) -> list[Line]:
        """Each model (known ones first), the reference values after their model, then the compare line."""
        out = []
        ref_models = (self.reference or {}).get("models") or {}
        ref_label = (self.reference or {}).get("label", "reference")
        for m in [m for m in MODELS if m in self.models] + [m for m in self.models if m not in MODELS]:
            mr = self.models[m]
            cells = [num(v) for p in POINTS for v in mr.acc.get(p, (None, None))]
            out.append(Line("", MODEL_NAMES.get(m, m), cells, mr.critical_point, creep(mr.creepage_max)))
            if m in ref_models:
                ref = [num((ref_models[m].get(p) or {}).get(k)) for p in POINTS for k in ("max", "rms")]
                out.append(Line("reference", f"{ref_label} ({MODEL_NAMES.get(m, m)})", ref))
        if any(v is not None for v in [*self.max_diff_pct.values(), *self.rms_diff_pct.values()]):
            cells = [pct(d.get(p)) for p in POINTS for d in (self.max_diff_pct, self.rms_diff_pct)]
            out.append(Line("compare", "", cells))
        return out


def as_dict(obj: Any) -> Any:
    # pydantic models (Scenario, Result) are accepted as well as their JSON dicts
    return obj.model_dump(mode="json") if hasattr(obj, "model_dump") else obj


def normalise(raw: dict, index: int) -> Row:
    raw = as_dict(raw)
    nested = isinstance(as_dict(raw.get("scenario")), dict) or isinstance(as_dict(raw.get("result")), dict)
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


def _from_nested(raw: dict) -> Row:
    scenario = as_dict(raw.get("scenario")) or {}
    result = as_dict(raw.get("result")) or {}
    track = scenario.get("track") or {}
    row = Row(label="", speed_kmh=scenario.get("speed_kmh"), track_type=track.get("type"),
              amplitude_mm=track.get("amplitude_mm"), wavelength_m=track.get("wavelength_m"),
              frequency_hz=track.get("frequency_hz"), quality=track.get("quality"),
              status="finished" if result else None, creepage_limit=scenario.get("creepage_limit"))
    comfort_top = result.get("comfort") or {}
    for m, mr in (result.get("models") or {}).items():
        acc = mr.get("acceleration") or {}
        row.models[m] = Model(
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
    row.judged_flange_contact = validity.get("flange_contact")
    row.linear_valid = verdict_of(validity) if validity else None
    compare = result.get("compare") or {}
    row.max_diff_pct = dict(compare.get("max_diff_pct") or {})
    row.rms_diff_pct = dict(compare.get("rms_diff_pct") or {})
    row.comfort_diff_pct = compare.get("comfort_diff_pct")
    return row


def _from_flat(raw: dict) -> Row:
    row = Row(label="", speed_kmh=raw.get("speed_kmh"), track_type=raw.get("track_type"),
              amplitude_mm=raw.get("amplitude_mm"), wavelength_m=raw.get("wavelength_m"),
              frequency_hz=raw.get("frequency_hz"), quality=raw.get("quality"), status=raw.get("status"),
              max_creepage=raw.get("max_creepage"), creepage_limit=raw.get("creepage_limit"),
              judged_flange_contact=raw.get("flange_contact"))
    # the batch table's columns (app/table.py) or a hand-made row: the same rule on the same parts
    parts = {k: raw.get(k) for k in ("max_creepage", "creepage_limit", "flange_contact", "linear_model_valid")}
    row.linear_valid = verdict_of(parts) if any(v is not None for v in parts.values()) else None
    for m in MODELS:
        acc = {p: (raw.get(f"{m}_{p}_max_ms2"), raw.get(f"{m}_{p}_rms_ms2")) for p in POINTS}
        if any(v is not None for pair in acc.values() for v in pair):
            row.models[m] = Model(acc=acc, critical_point=raw.get(f"{m}_critical_point"),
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


# ---------------------------------------------------------------------------------------------- formats


def num(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def pct(v: Any) -> str:
    return "" if v is None else f"{float(v):+.1f} %"


def creep(v: Any) -> str:
    """Creepage to 3 significant digits; below 1e-4 in powers of ten (2e-6 is 2.00e-6, not 0.00000)."""
    if v is None or not math.isfinite(float(v)):
        return ""
    v = float(v)
    if v == 0 or abs(v) >= 1e-4:
        return f"{v:.3g}" if abs(v) < 1 else f"{v:.3f}"
    mantissa, exponent = f"{v:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}"
