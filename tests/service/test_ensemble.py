"""Ensembles of random-track seeds as one batch, their statistics endpoint, and the synchronous spectral
response, against real Redis and real workers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from .utils import poll_status

# the fast loop (-m "not slow") leaves these out: ensembles of real runs: about 15 s
pytestmark = pytest.mark.slow

# short runs: 15 s at 100 km/h, both models, a few hundred milliseconds each
BASE = {"speed_kmh": 100, "track": {"type": "random", "quality": "QN1", "scaling": "spectrum"},
        "duration_s": 15, "sample_rate_hz": 100}


def test_ensemble_batch_runs_every_seed_and_reports_mean_sd_and_both_intervals(client, workers):
    r = client.post("/batches", json={"title": "ens", "ensemble": {"scenario": BASE, "n_seeds": 5, "first_seed": 3}})
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert accepted["total"] == 5 and len(set(accepted["scenario_ids"])) == 5
    workers.start(2)
    poll_status(client, f"/batches/{accepted['id']}?include_results=false", 120, until=("finished",))

    rows = client.get(f"/batches/{accepted['id']}/results").json()
    body = client.get(f"/batches/{accepted['id']}/ensemble").json()
    assert len(body["ensembles"]) == 1
    ens = body["ensembles"][0]
    assert ens["n"] == 5 and ens["n_missing"] == 0 and sorted(ens["seeds"]) == [3, 4, 5, 6, 7]
    assert "seed" not in ens["scenario"]["track"]

    # the statistics are those of the table's own per-seed values
    for model in ("linear", "nonlinear"):
        vals = np.array([row[f"{model}_front_rms_ms2"] for row in rows])
        st = ens["models"][model]["acceleration_rms.front"]
        assert math.isclose(st["mean"], vals.mean(), rel_tol=1e-12)
        assert math.isclose(st["sd"], vals.std(ddof=1), rel_tol=1e-12)
        lo, hi = st["ci95_mean"]
        # t_{0.975, 4} = 2.7764 (Student's t table)
        assert math.isclose(hi - lo, 2 * 2.7764 * vals.std(ddof=1) / math.sqrt(5), rel_tol=1e-4)
        p_lo, p_hi = st["p2_5_p97_5"]
        assert vals.min() <= p_lo <= p_hi <= vals.max()
    lin = np.array([row["linear_front_rms_ms2"] for row in rows])
    non = np.array([row["nonlinear_front_rms_ms2"] for row in rows])
    assert math.isclose(ens["difference"]["acceleration_rms.front"]["mean"], (lin - non).mean(),
                        rel_tol=1e-9, abs_tol=1e-15)
    assert math.isclose(ens["difference_pct"]["acceleration_rms.front"]["mean"],
                        ((lin - non) / non * 100).mean(), rel_tol=1e-9, abs_tol=1e-12)
    # the exact spectral expectation is given beside the mean, and the five 15 s runs scatter around it
    spec = ens["spectral"]["acceleration_rms"]["front"]
    assert 0.7 < ens["models"]["linear"]["acceleration_rms.front"]["mean"] / spec < 1.3

    # the report shows the ensemble section beside the table
    html = client.get(f"/batches/{accepted['id']}/report").text
    assert "Ensemble" in html and "spectral" in html


def test_ensemble_request_errors_name_the_field(client):
    harmonic = {"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 1, "wavelength_m": 50}}
    r = client.post("/batches", json={"ensemble": {"scenario": harmonic, "n_seeds": 3}})
    assert r.status_code == 422 and "random track" in r.text
    r = client.post("/batches", json={"ensemble": {"scenario": BASE, "seeds": [1, 1]}})
    assert r.status_code == 422 and "seeds" in r.text
    r = client.post("/batches", json={"ensemble": {"scenario": BASE, "seeds": [1, 2], "n_seeds": 2}})
    assert r.status_code == 422 and "exactly one" in r.text
    r = client.post("/batches", json={"ensemble": {"scenario": BASE, "n_seeds": 2}, "scenarios": [BASE]})
    assert r.status_code == 422


def test_stochastic_endpoint_answers_synchronously_and_scales_with_the_level(client, workers):
    workers.start(1)  # a miss is computed by a queued job (service.deferred)
    low = client.post("/analysis/stochastic", json={**BASE, "track": {**BASE["track"], "quality": "QN1"}})
    high = client.post("/analysis/stochastic", json={**BASE, "track": {**BASE["track"], "quality": "QN2"}})
    assert low.status_code == high.status_code == 200, low.text
    a, b = low.json(), high.json()
    assert set(a["acceleration_rms"]) == {"centre", "front", "rear"} and len(a["creepage_rms"]) == 8
    # QN2 is the ORE "high" level: the PSD is A_high / A_low = 6.125e-7 / 2.119e-7 times QN1's everywhere,
    # so every RMS of the linear model scales by its square root
    ratio = math.sqrt(6.125e-7 / 2.119e-7)
    for p in ("centre", "front", "rear"):
        assert math.isclose(b["acceleration_rms"][p] / a["acceleration_rms"][p], ratio, rel_tol=1e-9)
    r = client.post("/analysis/stochastic", json={"speed_kmh": 100, "track": {"type": "isolated", "amplitude_mm": 1}})
    assert r.status_code == 422 and "random track" in r.text
    r = client.post("/analysis/stochastic", json={**BASE, "speed_kmh": 300})
    assert r.status_code == 422 and "unstable" in r.text


def test_a_track_inside_its_fade_in_or_a_band_too_narrow_is_refused_before_any_job(client):
    # no worker runs: a deferred miss would wait 60 s for one and answer 503; these are 422s at validation
    random = {"type": "random", "quality": "QN1"}
    inside = {"speed_kmh": 160, "track": {**random, "length_m": 20, "fade_in_m": 100}}
    narrow = {"speed_kmh": 160, "track": {**random, "wavelength_band_m": [999, 1000]}}
    for path, body, field in (("/analysis/stochastic", inside, "track.fade_in_m"),
                              ("/analysis/stochastic", narrow, "track.wavelength_band_m"),
                              ("/scenarios", narrow, "track.wavelength_band_m")):
        r = client.post(path, json=body)
        assert r.status_code == 422 and [e["field"] for e in r.json()["errors"]] == [field], (path, r.text)
    # the time-domain run of a track inside its fade-in is what it says (its maximum zeta_adm): accepted
    assert client.post("/scenarios", json=inside).status_code == 202


def test_submit_seeds_runs_an_ensemble_and_writes_its_statistics(live_server, workers, tmp_path, capsys):
    from app import client as submit

    workers.start(1)
    path = tmp_path / "random.json"
    path.write_text(json.dumps({**BASE, "models": ["linear"], "duration_s": 10}))
    out, stats = tmp_path / "rows.json", tmp_path / "ensemble.json"
    assert submit.main([str(path), "--url", live_server, "--wait", "--poll", "0.1", "--seeds", "3",
                        "--out", str(out), "--ensemble-out", str(stats)]) == 0
    rows = json.loads(out.read_text())
    assert len(rows) == 3 and all(r["status"] == "finished" for r in rows)
    (ens,) = json.loads(stats.read_text())["ensembles"]
    assert sorted(ens["seeds"]) == [0, 1, 2]
    front = [r["linear_front_rms_ms2"] for r in rows]
    assert math.isclose(ens["models"]["linear"]["acceleration_rms.front"]["mean"], float(np.mean(front)),
                        rel_tol=1e-12)
    err = capsys.readouterr().err
    assert "QN1, 3 seeds" in err and "RMS front: spectral" in err
    # --seeds takes one scenario, not a batch
    path.write_text(json.dumps({"scenarios": [BASE]}))
    assert submit.main([str(path), "--url", live_server, "--seeds", "3"]) == 2
