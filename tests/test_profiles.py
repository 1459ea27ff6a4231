"""Profile tables: the shipped S1002 and 60E1 against the dimensions their standards print, and the
validation of user tables (each problem named)."""

import numpy as np
import pytest

from raildyn_core.contact.profiles import (
    ProfileError,
    profile_from_spec,
    rail_60e1,
    read_csv_profile,
    s1002,
    s1002_height,
    validate_profile,
)


def test_s1002_is_continuous_and_has_the_standard_flange():
    b = (-62.764705882, -49.662510381, -39.764473993, -38.426669071, -35.0, -26.0, 32.15796)
    # the sections A-H meet: F on both sides of every bound agrees to a few um
    for s in b:
        lo, hi = s1002_height(np.array([s - 1e-7, s + 1e-7]))
        assert abs(lo - hi) < 2e-4, s
    # EN 13715 S1002 nominal: flange height 28 mm (flange tip at s = -55), flange thickness Sd = 32.5 mm
    # measured 10 mm below the measuring circle, i.e. at s = -(70 - 32.5); z(0) = 0; tread 1:15 field side
    f = s1002_height(np.array([-55.0, -37.5, 0.0]))
    assert f[0] == pytest.approx(28.0, abs=1e-9)
    assert f[1] == pytest.approx(10.0, abs=1e-6)
    assert f[2] == 0.0
    w = s1002()
    assert w.y[0] == -70.0 and w.y[-1] == 60.0 and np.all(np.diff(w.y) > 0)
    slope = np.gradient(w.z, w.y)
    assert slope[w.y > 40].mean() == pytest.approx(1 / 15, rel=1e-3)  # section A, the 1:15 field-side cone


def test_60e1_head_is_72_mm_wide_and_built_of_tangent_arcs():
    r = rail_60e1()
    assert r.z.max() == 0.0 and r.z[np.argmin(np.abs(r.y))] == 0.0
    # R300 crown: drop at the end of R300 (x = 10.228 mm) is 300 - sqrt(300^2 - x^2)
    x1 = 20.456 / 2
    assert np.interp(x1, r.y, r.z) == pytest.approx(-(300 - np.sqrt(300**2 - x1**2)), abs=1e-4)
    # the head is 72 mm wide where R13 ends (about 14.3 mm below the top): |y| = 36 there
    z36 = np.interp(36.0, r.y, r.z)
    assert -15.0 < z36 < -14.0
    # tangent arcs: the slope is continuous (no kink) across both arc junctions
    d = np.gradient(r.z, r.y)
    for x in (x1, 52.053 / 2):
        i = int(np.argmin(np.abs(r.y - x)))
        assert abs(d[i + 3] - d[i - 3]) < 0.01, x
    assert np.allclose(np.interp(-r.y, r.y, r.z), r.z)  # symmetric


def _ok_table(n=40):
    y = np.linspace(-30, 30, n)
    return y, -(y**2) / 600


@pytest.mark.parametrize("y, z, words", [
    ([0, 1, 2], [0, 0, 0], "too few points"),
    (np.linspace(-0.03, 0.03, 20), np.zeros(20), "units cannot be mm"),
    (np.linspace(-300, 300, 20), np.zeros(20), "units cannot be mm"),
    (np.r_[np.linspace(-30, 0, 20), np.linspace(-1, 30, 20)], np.zeros(40), "unsorted"),
    (np.r_[np.linspace(-30, -10, 20), np.linspace(0, 30, 20)], np.zeros(40), "a jump"),
    (np.r_[np.linspace(0, 20, 21), np.linspace(20, 10, 11)[1:], [10.5]],
     np.r_[np.zeros(21), np.linspace(0, 5, 11)[1:], [-3.0]], "self-intersecting"),
    (np.linspace(-30, 30, 20), np.r_[np.zeros(19), np.nan], "finite"),
])
def test_bad_tables_are_refused_naming_the_field_and_the_problem(y, z, words):
    with pytest.raises(ProfileError, match=words) as e:
        validate_profile(y, z, kind="rail", field="rail_profile")
    assert str(e.value).startswith("rail_profile: ") and isinstance(e.value, ValueError)


def test_self_intersecting_case_really_crosses():
    # the parametrised case above: a loop back over y in [10, 20] whose last segment goes under the start
    y = np.r_[np.linspace(0, 20, 21), np.linspace(20, 10, 11)[1:], [10.5]]
    z = np.r_[np.zeros(21), np.linspace(0, 5, 11)[1:], [-3.0]]
    with pytest.raises(ProfileError, match="self-intersecting"):
        validate_profile(y, z, kind="wheel", field="wheel_profile")
    # the same points with the last one above the start line loop back without crossing: only "unsorted"
    z2 = z.copy()
    z2[-1] = 2.0
    with pytest.raises(ProfileError, match="unsorted"):
        validate_profile(y, z2, kind="wheel", field="wheel_profile")


def test_csv_and_json_tables_give_the_same_profile():
    y, z = _ok_table()
    text = "y;z\n" + "\n".join(f"{a};{b}" for a, b in zip(y, z, strict=True))
    p = read_csv_profile(text, kind="rail", field="rail_profile")
    q = profile_from_spec({"y_mm": list(y), "z_mm": list(z)}, kind="rail", field="rail_profile")
    assert np.allclose(p.y, q.y) and np.allclose(p.z, q.z)
    with pytest.raises(ProfileError, match="row 3"):
        read_csv_profile("y,z\n1,2\n3\n", kind="rail", field="rail_profile")
    with pytest.raises(ProfileError, match="unknown wheel profile 'S78'"):
        profile_from_spec("S78", kind="wheel", field="wheel_profile")


def test_the_schema_names_exactly_the_shipped_profiles():
    # the request's enums are written out for the type checker: they must be the registries' names
    from raildyn_core.contact.profiles import MIN_POINTS, RAIL_PROFILES, WHEEL_PROFILES
    from raildyn_core.schema.contact_geometry import ContactGeometry, PointTable

    schema = ContactGeometry.model_json_schema()["properties"]
    for field, shipped in (("wheel_profile", WHEEL_PROFILES), ("rail_profile", RAIL_PROFILES)):
        names = {b.get("const") for b in schema[field]["anyOf"]} | {
            v for b in schema[field]["anyOf"] for v in b.get("enum", ())}
        assert names - {None} == set(shipped), field
    assert PointTable.model_json_schema()["properties"]["y_mm"]["minItems"] == MIN_POINTS
