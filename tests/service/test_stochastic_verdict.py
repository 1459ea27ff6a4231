"""POST /analysis/stochastic: the whole validity rule and the request's confidence (issue #20, item 2)."""

from __future__ import annotations

ISSUE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500, "scaling": "spectrum"}}


def test_issue_case_is_invalid_and_confidence_is_a_validated_request_field(client, workers):
    workers.start(1)  # a miss is computed by a queued job (service.deferred)
    r = client.post("/analysis/stochastic", json=ISSUE)
    assert r.status_code == 200, r.text
    v, flange = r.json()["validity"], r.json()["flange"]
    assert v["linear_model_valid"] is False and v["confidence"] == 0.95 and v["limited_by"] == ["flange"]
    assert v["linear_model_valid_probability"] <= 1 - flange["contact_probability"]
    low = client.post("/analysis/stochastic", json={**ISSUE, "confidence": 0.2}).json()["validity"]
    assert low["linear_model_valid"] is True and low["confidence"] == 0.2
    for bad in (0, 1, 1.2, "0.9"):
        r = client.post("/analysis/stochastic", json={**ISSUE, "confidence": bad})
        assert r.status_code == 422, (bad, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
        assert any(e["field"] == "confidence" for e in r.json()["errors"]), r.text
