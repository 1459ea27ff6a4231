"""POST /analysis/conicity: the contract's keys, and a bad profile table as a 422 naming its field."""


def test_http_route_answers_and_refuses_with_a_422_naming_the_field(client, workers):
    workers.start(1)  # a miss is computed by a queued job (service.deferred)
    r = client.post("/analysis/conicity", json={"amplitudes_mm": [3], "rail_inclination": 0.05})
    assert r.status_code == 200, r.text
    assert set(r.json()) >= {"amplitude_mm", "equivalent_conicity", "delta_r_mm"}
    r = client.post("/analysis/conicity", json={"rail_profile": {"y_mm": [0, 1, 2], "z_mm": [0, 0, 0]}})
    assert r.status_code == 422
    assert "rail_profile" in r.text and "at least 10" in r.text  # the schema's minItems, as the check's
    r = client.post("/analysis/conicity", json={"wheel_profile": "S78"})  # not shipped: the schema's enum says so
    assert r.status_code == 422 and "wheel_profile" in r.text and "S1002" in r.text, r.text


def test_profiles_that_never_meet_are_a_422_not_a_server_error(client, workers):
    workers.start(1)  # the core refuses the pair in the job; the route serves its 422
    # each table is valid on its own; the wheel lies 500 mm outboard of its measuring circle's place
    y = [500 + 0.5 * i for i in range(120)]
    r = client.post("/analysis/conicity", json={"wheel_profile": {"y_mm": y, "z_mm": [0.0] * 120}})
    assert r.status_code == 422, r.text
    assert "wheel_profile" in r.text and "do not meet" in r.text
