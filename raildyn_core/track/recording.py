"""A track recording as engineers have it (CSV from a recording car) turned into a measured track.

``import_recording(mapping)`` parses the CSV text with its column mapping, checks every cell, converts
the units, builds the centreline, cleans and resamples it, optionally band-passes it to an EN 13848
wavelength range, and states what it did (``cleaning``) and the track quality (``quality``). The
result's ``track`` is the ``{"type": "measured", "x_m", "zeta_mm"}`` document a scenario takes.

Choices, each stated in the ``cleaning`` block of the result:

- **Chainage** must increase strictly. A decrease or a repeat is refused (422 naming the row): sorting
  would splice the alignment of a reversed run or of a km-post that restarts, and a recording whose
  km-posts jump *back* cannot be placed on one axis without knowing the true distance.
- **Uneven steps** are resampled to a uniform step (the median step of the file, or ``step_m``) by
  linear interpolation; the shortest and longest steps found are reported.
- **Gaps** (a step longer than 1.5 x the uniform step) are bridged by the same interpolation up to
  ``max_gap_m`` (default 5 m: shorter than the 3 m - 25 m D1 band's long end, so no whole D1 wave is
  invented) and refused beyond, with the row. A forward km-post jump is a gap.
- **Spikes**: a sample further than max(6 robust sigma, ``spike_floor_mm``) from the median of its 5
  neighbours (robust sigma = 1.4826 x median absolute residual) is replaced by the linear
  interpolation of the samples around it; the count
  and the largest removed are reported. 6 sigma: a Gaussian residual exceeds it once in 5e8 samples.
- **Centreline**: ``alignment_column`` as given, or the mean of the two rails' ``alignment_columns``
  (a gauge offset carried by the rails' columns cancels). ``sign``: ``"right"`` (default) keeps the
  model's convention (y positive toward the right rail), ``"left"`` negates.
- **Band** (optional): ``"D1"`` 3-25 m, ``"D2"`` 25-70 m, ``"D3"`` 70-150 m, the wavelength ranges of
  EN 13848-1 (as quoted in issue #26; the standard's text was not read): a zero-phase 4th-order
  Butterworth band-pass in wavenumber (our choice of filter).

Quality: over consecutive 200 m sections (the section EN 13848-6's standard deviation uses, per a
secondary source, Krug on EN 13848-6; the last shorter part is a section of its own if at least
100 m), per band D1/D2/D3 the standard deviation and the peak |value| of the band-passed centreline,
and the UIC 518 class of the D1 peak per speed band of ``UIC518_ALIGNMENT_LIMITS_MM`` (QN1 up to its
QN1 limit, QN2 up to its QN2 limit, else QN3). The leaflet's standard-deviation limits were not found
in an accessible source, so the classification is by the peak only.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from raildyn_core.track.spectrum import UIC518_ALIGNMENT_LIMITS_MM

#: EN 13848-1 wavelength ranges of the alignment, m.
BANDS_M = {"D1": (3.0, 25.0), "D2": (25.0, 70.0), "D3": (70.0, 150.0)}
#: quality section, m (see the module doc) and the shortest tail that is a section of its own.
QUALITY_SECTION_M = 200.0
#: largest CSV text accepted, bytes: 40 MB is a 100 km recording at 0.25 m with four columns.
MAX_CSV_BYTES = 40_000_000
#: a step longer than this times the uniform step is a gap.
GAP_FACTOR = 1.5
SPIKE_SIGMAS = 6.0
SPIKE_WINDOW = 5


class RecordingError(ValueError):
    """A refused recording: ``field`` of the mapping, or ``row`` (1-based line of the file, the header
    is row 1) and ``column`` of the CSV, and the reason."""

    def __init__(self, reason: str, *, field: str | None = None, row: int | None = None,
                 column: str | None = None, too_large: bool = False) -> None:
        where = []
        if field:
            where.append(f"field {field!r}")
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {column!r}")
        super().__init__((", ".join(where) + ": " if where else "") + reason)
        self.reason, self.field, self.row, self.column, self.too_large = reason, field, row, column, too_large


#: A column's name: a header cell is read without its surrounding spaces, so is the name; a name must keep
#: a character then ("" is what a form sends for a field left empty, taken as not given). The pattern says
#: so in every engine that reads it: pydantic's (Rust, Unicode White_Space), a client's or schemathesis'
#: (ECMA-262, whose \s lacks U+0085 and has U+FEFF) and Python's str.strip (which also strips U+001C-1F):
#: a plain \S let U+0085 pass the schema and fail here.
NAME_CHAR = r"[^\s\x1c-\x1f\x85\ufeff]"
Column = Annotated[str, Field(min_length=1, max_length=200, pattern=NAME_CHAR,
                              description="a header cell's text; surrounding spaces are ignored")]


class RecordingColumns(BaseModel):
    """How to read a recording's columns (contract: "Stored tracks"): the mapping without the text, as
    the file upload's form fields take it."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(default="recording", max_length=200)
    # a line break ends a row and '"' quotes a cell: neither can also separate cells
    delimiter: Annotated[str, Field(min_length=1, max_length=1, pattern='^[^"\r\n]$',
                                    description="one character, not a line break nor '\"'")] = ","
    chainage_column: Column
    chainage_unit: Literal["m", "km"] = "m"
    alignment_columns: list[Column] | None = Field(
        default=None, min_length=2, max_length=2, description="[left rail, right rail]: their mean is the centreline")
    alignment_column: Column | None = Field(default=None, description="a centreline column")
    alignment_unit: Literal["mm", "m"] = "mm"
    sign: Literal["right", "left"] = Field(
        default="right", description="the direction the recording's positive alignment points to")
    gauge_column: Column | None = None
    step_m: float | None = Field(default=None, gt=0.01, le=10.0, description="uniform step; default the median")
    max_gap_m: float = Field(default=5.0, gt=0.0, le=50.0)
    spike_floor_mm: float = Field(default=2.0, gt=0.0)
    band: Literal["D1", "D2", "D3"] | None = None

    @field_validator("chainage_column", "alignment_columns", "alignment_column", "gauge_column")
    @classmethod
    def _stripped(cls, v: str | list[str] | None) -> str | list[str] | None:
        return [c.strip() for c in v] if isinstance(v, list) else v.strip() if v is not None else None

    @model_validator(mode="after")
    def _one_alignment(self) -> RecordingColumns:
        if (self.alignment_columns is None) == (self.alignment_column is None):
            raise ValueError("give either alignment_columns [left, right] or alignment_column")
        if self.chainage_column in (self.alignment_columns or [self.alignment_column or ""]):
            raise ValueError("the chainage column cannot also be an alignment column")
        return self


class RecordingMapping(RecordingColumns):
    """How to read a recording, with its text (``POST /tracks``)."""

    csv: str = Field(description="the file's text, a header row then one row per sample")


def _columns(m: RecordingMapping) -> list[str]:
    cols = [m.chainage_column] + (m.alignment_columns or [m.alignment_column or ""])
    return cols + ([m.gauge_column] if m.gauge_column else [])


def check_size(n_bytes: int) -> None:
    """Refuse a CSV text beyond MAX_CSV_BYTES (413 in the service) before anything is parsed."""
    if n_bytes > MAX_CSV_BYTES:
        raise RecordingError(f"{n_bytes} bytes exceeds the limit {MAX_CSV_BYTES}", field="csv", too_large=True)


def read_columns(m: RecordingMapping) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The mapped columns as floats and each sample's row in the file; any bad cell is a
    RecordingError naming its row and column."""
    try:
        reader = csv.reader(io.StringIO(m.csv), delimiter=m.delimiter)
        header = next(reader, None)
    except (csv.Error, TypeError) as e:
        raise RecordingError(f"cannot read the CSV with this delimiter: {e}", field="delimiter") from None
    if not header:
        raise RecordingError("empty file: a header row is needed", field="csv")
    header = [h.strip() for h in header]
    idx = {}
    for c in _columns(m):
        if c not in header:
            raise RecordingError(f"no such column in the header {header}", column=c)
        idx[c] = header.index(c)
    values: dict[str, list[float]] = {c: [] for c in idx}
    rows: list[int] = []
    try:
        parsed = list(reader)
    except csv.Error as e:
        raise RecordingError(f"not readable as CSV: {e}", field="csv") from None
    for row_no, row in enumerate(parsed, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue  # blank line
        for c, i in idx.items():
            if i >= len(row):
                raise RecordingError("missing cell (the row is short)", row=row_no, column=c)
            cell = row[i].strip()
            try:
                v = float(cell)
            except ValueError:
                raise RecordingError(f"not a number: {cell!r}", row=row_no, column=c) from None
            if not math.isfinite(v):
                raise RecordingError(f"not a finite number: {cell!r}", row=row_no, column=c)
            values[c].append(v)
        rows.append(row_no)
    n = len(values[m.chainage_column])
    if n < 4:
        raise RecordingError(f"{n} data rows, at least 4 are needed", field="csv")
    return {c: np.asarray(v) for c, v in values.items()}, np.asarray(rows)


def _bandpass(z: np.ndarray, step_m: float, band: tuple[float, float]) -> np.ndarray:
    fs = 1.0 / step_m  # samples per metre
    lo, hi = 1.0 / band[1], min(1.0 / band[0], 0.45 * fs)
    if hi <= lo or z.size < 16:
        return np.zeros_like(z)
    from scipy import signal  # here, not at import: scipy.signal is 0.5 s of the API's start-up

    sos = signal.butter(2, [lo, hi], btype="band", fs=fs, output="sos")
    # padded by even reflection over three of the band's longest wavelengths: the default (odd, 15
    # samples) rang at the ends, a 7 mm sine gave a D1 peak of 10.9 mm and the wrong QN class
    pad = min(z.size - 1, int(math.ceil(3.0 * band[1] * fs)))
    return signal.sosfiltfilt(sos, z, padlen=pad, padtype="even")


def quality(x_m: np.ndarray, zeta_mm: np.ndarray, step_m: float) -> dict:
    """Per 200 m section and band: standard deviation and peak, mm; the UIC 518 class of the D1 peak
    for every speed band of the leaflet (no speed is known at upload)."""
    per = max(1, int(round(QUALITY_SECTION_M / step_m)))
    n = zeta_mm.size
    k = max(1, n // per)
    if n - k * per >= per / 2:
        k += 1
    edges = [min(i * per, n) for i in range(k)] + [n]
    filtered = {b: _bandpass(zeta_mm, step_m, r) for b, r in BANDS_M.items()}
    sections = []
    for i in range(k):
        a, b = edges[i], edges[i + 1]
        sec: dict = {"from_m": float(x_m[a]), "to_m": float(x_m[b - 1])}
        for band, z in filtered.items():
            seg = z[a:b]
            sec[band] = {"std_mm": float(seg.std()), "peak_mm": float(np.abs(seg).max())}
        sec["qn_by_speed"] = {f"<= {v:g} km/h": qn_class(sec["D1"]["peak_mm"], v)
                              for v in sorted(UIC518_ALIGNMENT_LIMITS_MM)}
        sections.append(sec)
    return {"section_m": QUALITY_SECTION_M, "bands_m": {b: list(r) for b, r in BANDS_M.items()},
            "classified_by": "D1 peak against UIC 518 QN1/QN2 (raildyn_core.track.spectrum)",
            "sections": sections}


def qn_class(peak_mm: float, speed_kmh: float) -> str:
    """QN1 / QN2 / QN3 of a D1 peak at a speed (the band whose upper bound is the first >= the speed)."""
    bands = sorted(UIC518_ALIGNMENT_LIMITS_MM)
    upper = next((b for b in bands if speed_kmh <= b), bands[-1])
    lim = UIC518_ALIGNMENT_LIMITS_MM[upper]
    return "QN1" if peak_mm <= lim["QN1"] else "QN2" if peak_mm <= lim["QN2"] else "QN3"


def verdict_at(quality_doc: dict, speed_kmh: float) -> dict:
    """The UIC 518 class of every section at one speed and the worst of them (QN3 worst)."""
    per = [qn_class(sec["D1"]["peak_mm"], speed_kmh) for sec in quality_doc["sections"]]
    return {"speed_kmh": speed_kmh, "quality": max(per), "per_section": per,
            "classified_by": quality_doc["classified_by"]}


def verdict_of_track(x_m: list[float], zeta_mm: list[float], speed_kmh: float) -> dict | None:
    """``verdict_at`` of a measured track's own samples (resampled at their median step, as an upload
    is): what a result reports, the same for a stored track and the same samples inline. None for a
    track shorter than one section's half (no section to classify)."""
    x, z = np.asarray(x_m, dtype=float), np.asarray(zeta_mm, dtype=float)
    step = float(np.median(np.diff(x)))
    if x[-1] - x[0] < QUALITY_SECTION_M / 2:
        return None
    xu = x[0] + step * np.arange(int(math.floor((x[-1] - x[0]) / step + 1e-9)) + 1)
    doc = quality(xu, np.interp(xu, x, z), step)
    return verdict_at(doc, speed_kmh) | {"section_m": doc["section_m"],
                                         "d1_peak_mm": [sec["D1"]["peak_mm"] for sec in doc["sections"]]}


def import_recording(m: RecordingMapping) -> dict:
    """``{"name", "track", "length_m", "step_m", "samples", "cleaning", "quality"}``: see the module doc."""
    check_size(len(m.csv.encode()))
    cols, rows = read_columns(m)
    x = cols[m.chainage_column] * (1000.0 if m.chainage_unit == "km" else 1.0)
    d = np.diff(x)
    bad = np.flatnonzero(d <= 0.0)
    if bad.size:
        i = int(bad[0])
        raise RecordingError(f"chainage does not increase: {x[i + 1]:g} m after {x[i]:g} m "
                             "(refused, not sorted: see the cleaning rules)", row=int(rows[i + 1]),
                             column=m.chainage_column)
    scale = 1.0 if m.alignment_unit == "mm" else 1000.0
    if m.alignment_columns:
        z = 0.5 * (cols[m.alignment_columns[0]] + cols[m.alignment_columns[1]]) * scale
    else:
        z = cols[m.alignment_column or ""] * scale
    if m.sign == "left":
        z = -z
    over = np.flatnonzero(np.abs(z) > 100.0)
    if over.size:  # the scenarios' bound on a measured track (scenario.MeasuredTrack)
        i = int(over[0])
        raise RecordingError(f"centreline alignment {z[i]:g} mm beyond +-100 mm (check alignment_unit and "
                             "that the two rails' columns share one reference)", row=int(rows[i]),
                             column=(m.alignment_column or ",".join(m.alignment_columns or [])))
    step = float(m.step_m or np.median(d))
    gap_at = np.flatnonzero(d > GAP_FACTOR * step)
    longest = float(d[gap_at].max()) if gap_at.size else 0.0
    if longest > m.max_gap_m:
        i = int(gap_at[np.argmax(d[gap_at])])
        raise RecordingError(f"a gap of {d[i]:g} m (from {x[i]:g} to {x[i + 1]:g} m) exceeds max_gap_m = "
                             f"{m.max_gap_m:g} m", row=int(rows[i + 1]), column=m.chainage_column)
    xu = x[0] + step * np.arange(int(math.floor((x[-1] - x[0]) / step + 1e-9)) + 1)
    if xu.size < 4:
        raise RecordingError(f"{xu.size} samples at step {step:g} m: at least 4 are needed", field="step_m")
    zu = np.interp(xu, x, z)
    # spikes: against the running median of SPIKE_WINDOW samples
    from scipy import signal

    med = signal.medfilt(zu, SPIKE_WINDOW)
    r = zu - med
    sigma = 1.4826 * float(np.median(np.abs(r)))
    thr = max(SPIKE_SIGMAS * sigma, m.spike_floor_mm)
    spikes = np.abs(r) > thr
    spikes[:SPIKE_WINDOW // 2] = spikes[-(SPIKE_WINDOW // 2):] = False  # medfilt pads the ends with 0
    biggest = float(np.abs(r[spikes]).max()) if spikes.any() else 0.0
    if spikes.any():  # interpolated between the samples around them
        zu[spikes] = np.interp(xu[spikes], xu[~spikes], zu[~spikes])
    if m.band:
        zu = _bandpass(zu, step, BANDS_M[m.band])
    cleaning = {
        "chainage": "strictly increasing required (a decrease or repeat is refused, never sorted)",
        "resampled_step_m": step, "input_steps_m": [float(d.min()), float(d.max())],
        "gaps_interpolated": int(gap_at.size), "longest_gap_m": longest, "max_gap_m": m.max_gap_m,
        "spikes_replaced": int(spikes.sum()), "largest_spike_mm": biggest, "spike_threshold_mm": thr,
        "centreline": "mean of " + " and ".join(m.alignment_columns) if m.alignment_columns else m.alignment_column,
        "rounding": "x_m to 1e-6 m, zeta_mm to 1e-4 mm",
        "sign": m.sign, "band": m.band, "band_m": list(BANDS_M[m.band]) if m.band else None,
    }
    # rounded to 1 um of chainage and 0.1 um of alignment (far below a recording car's resolution): the
    # JSON every scenario using the track carries is then about half as long as at full precision
    out = {"name": m.name, "length_m": float(xu[-1] - xu[0]), "step_m": step, "samples": int(xu.size),
           "track": {"type": "measured", "x_m": np.round(xu, 6).tolist(), "zeta_mm": np.round(zu, 4).tolist()},
           "cleaning": cleaning, "quality": quality(xu, zu, step)}
    if m.gauge_column:
        g = cols[m.gauge_column]
        out["gauge_mm"] = {"mean": float(g.mean()), "min": float(g.min()), "max": float(g.max())}
    return out
