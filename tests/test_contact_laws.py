"""Contact laws and geometries behind their protocols (issue #22 item 2)."""

import pytest

from raildyn_core.contact.laws import KALKER, LAWS, MODEL_LAW, POLACH, ContactLaw
from raildyn_core.models.geometries import GEOMETRIES, geometry_for, geometry_of
from raildyn_core.models.params import pack
from raildyn_core.schema.contact_geometry import ContactGeometry
from raildyn_core.vehicle import DEFAULT_VEHICLE, contact_constants


def test_both_laws_follow_the_protocol_and_each_model_names_its_own():
    assert all(isinstance(law, ContactLaw) for law in LAWS.values())
    assert MODEL_LAW == {"linear": KALKER, "nonlinear": POLACH}
    P = pack(DEFAULT_VEHICLE, 100 / 3.6)
    assert POLACH.spin_factor(P.a0 / P.b0) == P.k_spin  # what Params compiles in
    assert KALKER.linear_constants(P) == POLACH.linear_constants(P)


# one creepage at a time: with several, Polach's coefficient of (28) follows the creepage's direction,
# which Kalker's constant coefficients do not (analysis.critical_speed's note on the onset)
@pytest.mark.parametrize("nu_x, nu_y, nu_s", [(1e-6, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 1e-6),
                                              (-2e-6, 0.0, 0.0), (0.0, 0.0, -1e-5)])
def test_polach_tends_to_kalkers_linear_law_at_small_creepage(nu_x, nu_y, nu_s):
    c = contact_constants(DEFAULT_VEHICLE)
    args = (c.Q_w, c.a, c.b, nu_x, nu_y, nu_s, DEFAULT_VEHICLE.mu, DEFAULT_VEHICLE.G, c.C11, c.C22, c.C23)
    kx, ky = KALKER.forces(*args)
    px, py = POLACH.forces(*args)
    scale = max(abs(kx), abs(ky))
    assert px == pytest.approx(kx, abs=2e-3 * scale) and py == pytest.approx(ky, abs=2e-3 * scale)


def test_the_registry_picks_the_geometry_of_a_request_and_of_a_vehicle():
    assert geometry_for("paper") is GEOMETRIES["paper"] is geometry_for(None)
    table = geometry_for(ContactGeometry())
    assert table is GEOMETRIES["table"]
    v, _ = table.linear(DEFAULT_VEHICLE, ContactGeometry())
    assert geometry_of(v) is table and geometry_of(DEFAULT_VEHICLE) is GEOMETRIES["paper"]
    P = pack(v, 50.0)
    assert table.nonlinear(v, P)[1].shape[1] > 0  # a kernel table
    assert GEOMETRIES["paper"].nonlinear(DEFAULT_VEHICLE, P)[1].shape[1] == 0  # the cone: empty
    assert table.derived(v)["linearisation_amplitude_mm"] == 3.0 and GEOMETRIES["paper"].derived(v) == {}
    with pytest.raises(ValueError, match="contact_geometry"):
        geometry_for("cone")
