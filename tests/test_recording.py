"""Track recordings (raildyn_core/track/recording.py): parsing, cleaning, quality, refusals, and the
response of the vehicle to a recording made from a known sine."""

import math

import numpy as np
import pytest

from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.track.recording import (
    MAX_CSV_BYTES,
    RecordingError,
    RecordingMapping,
    import_recording,
    qn_class,
    verdict_at,
)
from raildyn_core.vehicle import DEFAULT_VEHICLE

GAUGE_MM = 1435.0


def _csv(x_m, left_mm, right_mm, gauge=None, delimiter=";"):
    head = ["km", "left_mm", "right_mm"] + (["gauge"] if gauge is not None else [])
    lines = [delimiter.join(head)]
    for i, x in enumerate(x_m):
        row = [f"{x / 1000.0:.7f}", f"{left_mm[i]:.6f}", f"{right_mm[i]:.6f}"]
        if gauge is not None:
            row.append(f"{gauge[i]:.3f}")
        lines.append(delimiter.join(row))
    return "\n".join(lines) + "\n"


def _mapping(text, **kw):
    base = dict(name="t", csv=text, delimiter=";", chainage_column="km", chainage_unit="km",
                alignment_columns=["left_mm", "right_mm"], alignment_unit="mm")
    base.update(kw)
    return RecordingMapping(**base)


def _sine_recording(length_m, step_m, amp_mm, lam_m, phase_m=0.0):
    x = np.arange(0.0, length_m + 1e-9, step_m)
    z = amp_mm * np.cos(2 * np.pi * (x + phase_m) / lam_m)
    # each rail's lateral position: the centreline +- half the gauge, so only their mean is zeta
    return x, _csv(x, z + GAUGE_MM / 2, z - GAUGE_MM / 2, gauge=np.full(x.size, GAUGE_MM)), z


def test_sine_recording_gives_the_harmonic_response_and_exactly_the_inline_track():
    V_KMH, LAM, AMP = 150.0, 40.0, 1.0
    v = DEFAULT_VEHICLE
    s0 = v.a_c + v.a_b  # the harmonic track's front-wheelset abscissa: same phase as eq. (57)
    x, text, z = _sine_recording(1000.0, 0.25, AMP, LAM, phase_m=s0)
    rec = import_recording(_mapping(text))
    assert rec["step_m"] == pytest.approx(0.25) and rec["length_m"] == pytest.approx(1000.0)
    assert rec["cleaning"]["spikes_replaced"] == 0
    np.testing.assert_allclose(rec["track"]["zeta_mm"], z, atol=6e-5)  # gauge offset cancelled (0.1 um rounding)
    # the carbody's lightly damped start-up transient (the harmonic track starts abruptly, the recording
    # fades in over 50 m) is down to about 2 % of the centre's peak after 12 s (5 % after 6 s)
    common = dict(speed_kmh=V_KMH, models=["linear"], duration_s=20.0, evaluation_start_s=12.0)
    meas = simulate(Scenario(track=rec["track"], **common)).result.models["linear"]
    inline = simulate(Scenario(track={"type": "measured", "x_m": x.tolist(), "zeta_mm": z.tolist()},
                               **common)).result.models["linear"]
    harm = simulate(Scenario(track={"type": "harmonic", "amplitude_mm": AMP, "wavelength_m": LAM},
                             **common)).result.models["linear"]
    for p in ("centre", "front", "rear"):
        a, h = meas.acceleration[p], harm.acceleration[p]
        assert a.rms == pytest.approx(h.rms, rel=0.02), p
        assert a.max == pytest.approx(h.max, rel=0.02), p
        # the inline track of the exact sine at the same chainage: the same run but for the stored
        # samples' rounding to 0.1 um, 1e-4 of the 1 mm amplitude (the response is linear in the input)
        assert a.rms == pytest.approx(inline.acceleration[p].rms, rel=1e-4), p
        assert a.max == pytest.approx(inline.acceleration[p].max, rel=1e-4), p


def test_uneven_chainage_is_resampled_and_gaps_bridged_up_to_the_limit():
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.uniform(0.2, 0.3, 2000))
    x = np.concatenate([x[:1000], x[1000:] + 3.0])  # a 3 m gap
    z = 2.0 * np.sin(2 * np.pi * x / 30.0)
    rec = import_recording(_mapping(_csv(x, z, z)))
    c = rec["cleaning"]
    assert c["gaps_interpolated"] == 1
    assert c["longest_gap_m"] == pytest.approx(x[1000] - x[999], abs=2e-4)  # the CSV's 0.1 mm
    xu = np.asarray(rec["track"]["x_m"])
    np.testing.assert_allclose(np.diff(xu), rec["step_m"], rtol=1e-9)
    with pytest.raises(RecordingError, match=r"row 1002.*column 'km'.*gap"):
        import_recording(_mapping(_csv(x, z, z), max_gap_m=2.0))


def test_spike_is_replaced_and_counted():
    x = np.arange(0.0, 500.0, 0.25)
    z = 1.0 * np.sin(2 * np.pi * x / 50.0)
    zs = z.copy()
    zs[700] += 15.0
    rec = import_recording(_mapping(_csv(x, zs, zs)))
    assert rec["cleaning"]["spikes_replaced"] == 1
    assert rec["cleaning"]["largest_spike_mm"] == pytest.approx(15.0, abs=0.1)
    assert abs(rec["track"]["zeta_mm"][700] - z[700]) < 1e-3  # interpolated: sine curvature x step^2


def test_quality_against_hand_computation():
    """A 10 m wave of 2 mm (D1) on a 100 m wave of 5 mm (D3): in D1 the std of a sine is A/sqrt(2) and
    its peak A; in D3 the same for the long wave; D2 holds neither (small). 2 mm D1 peak is QN1 at
    every speed band (the smallest QN1 limit is 4 mm)."""
    x = np.arange(0.0, 1000.0, 0.25)
    z = 2.0 * np.sin(2 * np.pi * x / 10.0) + 5.0 * np.sin(2 * np.pi * x / 100.0)
    q = import_recording(_mapping(_csv(x, z, z)))["quality"]
    assert q["section_m"] == 200.0 and len(q["sections"]) == 5
    mid = q["sections"][2]  # away from the filter's ends
    assert mid["D1"]["std_mm"] == pytest.approx(2.0 / math.sqrt(2), rel=0.03)
    assert mid["D1"]["peak_mm"] == pytest.approx(2.0, rel=0.05)
    assert mid["D3"]["std_mm"] == pytest.approx(5.0 / math.sqrt(2), rel=0.1)
    assert mid["D2"]["std_mm"] < 0.3
    assert set(mid["qn_by_speed"].values()) == {"QN1"}
    assert qn_class(7.0, 160.0) == "QN2" and qn_class(9.0, 160.0) == "QN3"
    # 5 mm is QN1 up to 200 km/h (limit 5 mm), QN2 above (QN1 4 mm, QN2 6 mm for 200-300 km/h)
    q["sections"][1]["D1"]["peak_mm"] = 5.0
    assert verdict_at(q, 180.0)["quality"] == "QN1"
    assert verdict_at(q, 250.0)["quality"] == "QN2" and verdict_at(q, 250.0)["per_section"][1] == "QN2"


def test_band_option_keeps_only_that_range():
    x = np.arange(0.0, 1000.0, 0.25)
    z = 2.0 * np.sin(2 * np.pi * x / 10.0) + 5.0 * np.sin(2 * np.pi * x / 100.0)
    zd1 = np.asarray(import_recording(_mapping(_csv(x, z, z), band="D1"))["track"]["zeta_mm"])
    mid = slice(1000, 3000)
    assert np.std(zd1[mid]) == pytest.approx(2.0 / math.sqrt(2), rel=0.03)


def test_sign_and_single_column_and_units():
    x = np.arange(0.0, 100.0, 0.5)
    z = np.sin(x / 7.0)
    text = "pos_m,y_m\n" + "\n".join(f"{a},{b / 1000.0}" for a, b in zip(x, z, strict=True))
    rec = import_recording(RecordingMapping(csv=text, chainage_column="pos_m", alignment_column="y_m",
                                            alignment_unit="m", sign="left"))
    np.testing.assert_allclose(rec["track"]["zeta_mm"], -z, atol=6e-5)


@pytest.mark.parametrize("edit, match", [
    (lambda L: L.__setitem__(5, L[5].replace(L[5].split(";")[1], "abc")), r"row 6, column 'left_mm': not a number"),
    (lambda L: L.__setitem__(7, L[7].rsplit(";", 1)[0] + ";nan"), r"row 8, column 'right_mm': not a finite"),
    (lambda L: L.__setitem__(9, L[4]), r"row 10, column 'km': chainage does not increase"),
    (lambda L: L.__setitem__(3, L[3].rsplit(";", 1)[0]), r"row 4, column 'right_mm': missing cell"),
    (lambda L: L.__setitem__(0, "km;left;right_mm"), r"column 'left_mm': no such column"),
])
def test_refusals_name_row_and_column(edit, match):
    x = np.arange(0.0, 50.0, 0.5)
    lines = _csv(x, np.zeros(x.size), np.zeros(x.size)).splitlines()
    edit(lines)
    with pytest.raises(RecordingError, match=match):
        import_recording(_mapping("\n".join(lines)))


def test_unknown_unit_and_too_large():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="chainage_unit"):
        _mapping("km;left_mm;right_mm\n", chainage_unit="mile")
    with pytest.raises(RecordingError, match="exceeds the limit") as e:
        import_recording(_mapping("x" * (MAX_CSV_BYTES + 1)))
    assert e.value.too_large


def test_cli_track_import_writes_a_track_raildyn_run_takes(tmp_path, capsys):
    import json

    from raildyn_core.cli.main import main

    x, text, z = _sine_recording(300.0, 0.5, 1.0, 40.0)
    f = tmp_path / "rec.csv"
    f.write_text(text)
    out = tmp_path / "track.json"
    rc = main(["track", "import", str(f), "--out", str(out), "--delimiter", ";", "--chainage-column", "km",
               "--chainage-unit", "km", "--alignment-columns", "left_mm", "right_mm", "--gauge-column", "gauge"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["length_m"] == pytest.approx(300.0) and summary["gauge_mm"]["mean"] == pytest.approx(GAUGE_MM)
    track = json.loads(out.read_text())
    Scenario(speed_kmh=100.0, track=track, models=["linear"])  # a scenario takes it as it is
    np.testing.assert_allclose(track["zeta_mm"], z, atol=6e-5)
    # a bad cell: exit 2 with the row and column
    f.write_text(text.replace(text.splitlines()[3], "0.001;x;1"))
    assert main(["track", "import", str(f), "--out", str(out), "--delimiter", ";", "--chainage-column", "km",
                 "--chainage-unit", "km", "--alignment-columns", "left_mm", "right_mm"]) == 2
    assert "row 4, column 'left_mm'" in capsys.readouterr().err
    assert main(["track", "import", str(f), "--out", str(out), "--chainage-column", "km",
                 "--chainage-unit", "mile", "--alignment-column", "left_mm"]) == 2
    assert "chainage_unit" in capsys.readouterr().err


def test_alignment_beyond_100mm_is_refused_at_upload():
    x = np.arange(0.0, 50.0, 0.5)
    z = np.zeros(x.size)
    z[10] = 150.0
    with pytest.raises(RecordingError, match=r"row 12.*beyond \+-100 mm"):
        import_recording(_mapping(_csv(x, z, z)))
    # a wrong delimiter leaves one column: its header is named
    with pytest.raises(RecordingError, match=r"no such column in the header \['km;left_mm;right_mm'\]"):
        import_recording(_mapping(_csv(x, z * 0, z * 0), delimiter=","))


def test_band_peak_of_a_sine_is_its_amplitude_up_to_the_ends():
    """A 7 mm sine of 8 m (mid-D1) has a D1 peak of 7 mm in every section, the first and last included:
    the band-pass must not ring at the record's ends (it gave 10.9 mm, hence QN3 for a QN1 track)."""
    from raildyn_core.track.recording import quality, verdict_of_track

    x = np.arange(0.0, 400.0 + 1e-9, 0.5)
    z = 7.0 * np.cos(2 * np.pi * x / 8.0)
    q = quality(x, z, 0.5)
    for sec in q["sections"]:
        assert sec["D1"]["peak_mm"] == pytest.approx(7.0, rel=0.01)
        assert sec["D1"]["std_mm"] == pytest.approx(7.0 / np.sqrt(2), rel=0.01)
    # UIC 518: 8 mm is QN1 up to 120 km/h, 6 / 8 mm the QN1 / QN2 limits up to 160 km/h
    assert verdict_of_track(list(x), list(z), 120.0)["quality"] == "QN1"
    assert verdict_of_track(list(x), list(z), 125.0)["quality"] == "QN2"
    assert verdict_of_track(list(x[:100]), list(z[:100]), 120.0) is None  # 50 m: no section to classify


def test_a_column_name_needs_a_character_that_stripping_keeps_in_every_regex_engine():
    # the name's pattern (recording.NAME_CHAR) is read by pydantic (Rust regex), by Python's re and by
    # ECMA-262 clients; each must accept exactly the names that keep a character after str.strip, the
    # way the header's cells are read. U+0085 is whitespace to Rust and Python, not to ECMA's \s (a
    # schemathesis case named '\x85' once passed the schema and failed here).
    import re

    from pydantic import ValidationError

    from raildyn_core.track.recording import NAME_CHAR, RecordingMapping

    csv = "x,y_mm\n0,0\n"
    for code in [*range(0x3100), 0xFEFF]:
        ch = chr(code)
        keeps = bool(ch.strip()) and ch != "\ufeff"
        assert bool(re.search(NAME_CHAR, ch)) == keeps, hex(code)
        try:
            m = RecordingMapping(csv=csv, chainage_column=ch, alignment_column="y_mm")
        except ValidationError as e:
            assert not keeps, hex(code)
            assert "chainage_column" in str(e)
        else:
            assert keeps and m.chainage_column, hex(code)
    # a name with spaces around is kept without them, as its header cell is
    assert RecordingMapping(csv=csv, chainage_column=" x\x85", alignment_column="y_mm").chainage_column == "x"
