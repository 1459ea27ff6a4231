"""One validity rule everywhere (issue #20, item 2): "creepage below the limit AND no flange contact".

The rule is ``raildyn_core.verdict``; every path that gives a verdict (a run, the domain rows, the batch
table, ensembles, the report, the CLI, the stochastic analysis) must give the rule's answer on the same
inputs. The physics case is the issue's: 160 km/h on QN1 with ``"scaling": "spectrum"`` over 4.5 km,
where the creepage stays below the limit while the wheelsets reach the flange (6 mm) on about a third
of the seeds, and the stochastic estimate of flange contact is 0.65.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from app import table
from raildyn_core.analysis import domain_rows, domain_search, ensemble
from raildyn_core.analysis.domain_schema import DomainRequest
from raildyn_core.analysis.stochastic import StochasticRequest, stochastic
from raildyn_core.report.batch import write_report
from raildyn_core.report.rows import normalise
from raildyn_core.schema.scenario import Scenario
from raildyn_core.simulation.simulate import simulate
from raildyn_core.verdict import invalid_reasons, linear_model_valid, stochastic_verdict, verdict_of

LIMIT = 0.0015
ISSUE = {"speed_kmh": 160, "track": {"type": "random", "quality": "QN1", "length_m": 4500, "scaling": "spectrum",
                                     "wavelength_band_m": [3, 150]}}
CREEPAGES = (0.0, 0.0010, LIMIT, 0.0020, math.nan, math.inf)


# ------------------------------------------------------------------------------------------- the rule


@pytest.mark.parametrize(("creepage", "flange"), list(itertools.product(CREEPAGES, (False, True))))
def test_truth_table(creepage, flange):
    expected = (creepage < LIMIT) and not flange  # written out: below the limit (strictly) and no flange
    assert linear_model_valid(creepage, LIMIT, flange) is expected
    reasons = invalid_reasons(creepage, LIMIT, flange)
    assert (reasons == []) is expected
    assert ("creepage" in reasons) is not (creepage < LIMIT)  # at the limit, NaN and inf: not below it
    assert ("flange" in reasons) is flange


def test_a_validity_block_is_judged_by_its_parts_not_its_stored_verdict():
    # a block whose stored verdict contradicts its parts (the pre-#20 rule, or a hand-made row)
    assert verdict_of({"max_creepage": 0.001, "creepage_limit": LIMIT, "flange_contact": True,
                       "linear_model_valid": True}) is False
    assert verdict_of({"max_creepage": 0.002, "creepage_limit": LIMIT, "flange_contact": False,
                       "linear_model_valid": True}) is False
    assert verdict_of({"max_creepage": 0.001, "creepage_limit": LIMIT, "flange_contact": False}) is True
    # no flange part (stored before it existed): the stored verdict; nothing at all: no verdict
    assert verdict_of({"max_creepage": 0.001, "creepage_limit": LIMIT, "linear_model_valid": False}) is False
    assert verdict_of(None) is None and verdict_of({}) is None


def test_stochastic_rule_combines_both_parts_and_never_exceeds_either():
    for n_c, n_f in itertools.product((0.0, 0.01, 0.5, 3.0), (0.0, 0.02, 1.05, 4.0)):
        v = stochastic_verdict(n_c, n_f, 0.95)
        p_c, p_f, p = v["creepage_exceedance_probability"], v["flange_contact_probability"], \
            v["linear_model_valid_probability"]
        assert math.isclose(p, (1 - p_c) * (1 - p_f), rel_tol=1e-12)
        # a lower bound of P(valid) can never exceed P(no flange contact) or P(no creepage exceedance)
        assert p <= 1 - p_f + 1e-15 and p <= 1 - p_c + 1e-15
        assert v["linear_model_valid"] is (p >= 0.95)
    assert stochastic_verdict(0.0, 0.0, 0.95)["linear_model_valid"] is True
    for bad in (0.0, 1.0, -0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="confidence"):
            stochastic_verdict(0.0, 0.0, bad)


# --------------------------------------------------------------------------------- the stochastic path


def test_issue_case_is_invalid_by_flange_contact_whatever_the_creepage():
    sp = stochastic(ISSUE)
    v, p_f = sp["validity"], sp["flange"]["contact_probability"]
    assert p_f > 0.5 and v["exceedance_probability"] < 0.05  # the issue's numbers: 0.65 and 0.003
    assert v["flange_contact_probability"] == p_f
    assert v["linear_model_valid"] is False and v["confidence"] == 0.95 and v["limited_by"] == ["flange"]
    assert v["linear_model_valid_probability"] <= 1 - p_f
    # a creepage limit nothing reaches changes nothing: the flange alone makes it invalid
    loose = stochastic({**ISSUE, "creepage_limit": 1.0})["validity"]
    assert loose["exceedance_probability"] == 0.0 and loose["linear_model_valid"] is False
    assert math.isclose(loose["linear_model_valid_probability"], 1 - p_f, rel_tol=1e-12)


def test_confidence_sets_the_verdict():
    p = stochastic(ISSUE)["validity"]["linear_model_valid_probability"]  # about 0.35
    assert stochastic({**ISSUE, "confidence": p * 0.9})["validity"]["linear_model_valid"] is True
    assert stochastic({**ISSUE, "confidence": min(p * 1.1, 0.99)})["validity"]["linear_model_valid"] is False
    assert stochastic(ISSUE, confidence=p * 0.9)["validity"]["confidence"] == pytest.approx(p * 0.9)
    # a slower train on the same track: valid at the default confidence (P(valid) about 0.96)
    slow = stochastic({**ISSUE, "speed_kmh": 100})["validity"]
    assert slow["linear_model_valid"] is (slow["linear_model_valid_probability"] >= 0.95)
    for bad in (0, 1, 1.5, -0.2):
        with pytest.raises(ValueError, match="confidence"):
            StochasticRequest.model_validate({**ISSUE, "confidence": bad})


@pytest.fixture(scope="module")
def seeds():
    """Sixteen seeded time-domain linear runs of the issue's case (about 0.1 s each)."""
    sc = {**ISSUE, "models": ["linear"], "sample_rate_hz": 200}
    return [simulate(Scenario.model_validate({**sc, "track": {**sc["track"], "seed": s}})) for s in range(16)]


def test_the_estimates_are_conservative_against_seeded_runs(seeds):
    """P(flange contact) and P(creepage >= a) from Rice are not below the seeds' fractions (beyond two
    binomial standard errors), so P(valid) is not above the fraction of valid seeds."""
    n = len(seeds)

    def se(p: float) -> float:
        return 2 * math.sqrt(max(p * (1 - p), 0.25 / n) / n)

    sp = stochastic(ISSUE)["validity"]
    flange = np.mean([s.result.models["linear"].flange_contact for s in seeds])
    assert flange > 0  # the clearance is reached in the time domain too
    assert sp["flange_contact_probability"] >= flange - se(flange)
    valid = np.mean([s.result.validity.linear_model_valid for s in seeds])
    assert sp["linear_model_valid_probability"] <= valid + se(valid)
    for level in (9e-4, 1e-3, 1.2e-3):
        p = stochastic({**ISSUE, "creepage_limit": level})["validity"]["exceedance_probability"]
        frac = np.mean([s.result.models["linear"].creepage.max >= level for s in seeds])
        assert p >= frac - se(frac), (level, p, frac)


# ------------------------------------------------------------------- every other path, same inputs


def _flange_only_seed(seeds):
    """A seed whose run has flange contact while its creepage stays below the limit."""
    for s in seeds:
        m = s.result.models["linear"]
        if m.flange_contact and m.creepage.max < LIMIT:
            return s
    pytest.fail("no seed with flange contact below the creepage limit")


def test_run_verdict_is_the_rule(seeds):
    for s in seeds:
        v = s.result.validity
        m = s.result.models["linear"]
        assert v.linear_model_valid is linear_model_valid(m.creepage.max, LIMIT, m.flange_contact)
    v = _flange_only_seed(seeds).result.validity
    assert v.max_creepage < LIMIT and v.flange_contact and v.linear_model_valid is False


def test_batch_table_and_report_give_the_rules_verdict(seeds, tmp_path):
    docs = [(s.result.model_dump(mode="json"), s) for s in seeds[:6]]
    nested = [{"scenario": {**ISSUE, "track": {**ISSUE["track"], "seed": i}}, "result": d}
              for i, (d, _) in enumerate(docs)]
    for i, (doc, s) in enumerate(docs):
        row = table.row(i, "a" * 32, "finished", nested[i]["scenario"], doc)
        rule = linear_model_valid(row["max_creepage"], row["creepage_limit"], row["flange_contact"])
        assert row["linear_model_valid"] is rule is s.result.validity.linear_model_valid
        # the report reads the same verdict from the nested document and from the table's flat row
        assert normalise(nested[i], i).linear_valid is rule
        assert normalise(row, i).linear_valid is rule
    # a stored verdict of the old rule (creepage only) is not what the table or the report show
    s = _flange_only_seed(seeds)
    old = s.result.model_dump(mode="json")
    old["validity"]["linear_model_valid"] = True
    assert table.row(0, "b" * 32, "finished", ISSUE, old)["linear_model_valid"] is False
    assert normalise({"scenario": ISSUE, "result": old}, 0).linear_valid is False
    # the report's words say which part fails: the creepage is below the limit, the flange is reached
    path = write_report(tmp_path / "rep", [{"scenario": ISSUE, "result": old, "label": "flange only"}], "t")
    html = (path if path.suffix == ".html" else path / "index.html").read_text()
    assert "linear model NOT valid" in html and "&lt; limit" in html and "flange contact" in html


def test_ensemble_counts_valid_seeds_by_the_rule_and_gives_the_stochastic_verdict(seeds):
    entries = [({**ISSUE, "models": ["linear"], "track": {**ISSUE["track"], "seed": i}},
                s.result.model_dump(mode="json")) for i, s in enumerate(seeds[:8])]
    stats = ensemble.statistics(entries)
    rule = [linear_model_valid(r["validity"]["max_creepage"], r["validity"]["creepage_limit"],
                               r["validity"]["flange_contact"]) for _, r in entries]
    assert stats["linear_valid_fraction"] == pytest.approx(np.mean(rule))
    spec = stats["spectral"]
    assert spec["linear_model_valid"] is False
    assert spec["linear_model_valid_probability"] <= 1 - spec["flange_contact_probability"]


def test_domain_paths_apply_the_rule(monkeypatch):
    # the amplitude search: the creepage reaches the limit at 15 mm, the flange (6 mm) at 6 mm; the
    # largest valid amplitude is bounded by the flange, whatever the creepage
    def evaluate(a: float) -> dict:
        return {"failed": False, "max_creepage": 1e-4 * a, "max_displacement_mm": a,
                "flange_contact": a > 6.0}

    s = domain_search.largest_valid_amplitude(evaluate, 15.0, 50.0, LIMIT, 6.0, 1e-3, 1e-3, 40)
    assert 5.9 < s["amplitude_mm"] <= 6.0 and domain_search.limited_by(s, LIMIT, 6.0) == "flange"
    # the random rows: every combination of the judged run's parts, the rule's verdict and reason
    cases = list(itertools.product((0.001, 0.002), (False, True)))
    runs = iter(c for c in cases for _ in ("linear", "nonlinear"))

    def fake_run(req, v, spec, duration_s, models):
        c, f = next(runs)
        return {"failed": False, "max_creepage": c, "flange_contact": f, "max_displacement_mm": 7.0 if f else 3.0}

    monkeypatch.setattr(domain_rows, "_run", fake_run)
    req = DomainRequest.model_validate({"speeds_kmh": [100, 120, 140, 150],
                                        "track": {"type": "random", "qualities": ["QN1"]}})
    rows = domain_rows.random_rows(req, None)
    for row, (c, f) in zip(rows, cases, strict=True):
        assert row["linear_model_valid"] is linear_model_valid(c, LIMIT, f)
        reasons = invalid_reasons(c, LIMIT, f)
        assert row["limited_by"] == (reasons[0] if reasons else None)


def test_cli_stochastic_verdict_and_confidence(tmp_path, capsys):
    from raildyn_core.cli.main import main

    path = tmp_path / "issue.json"
    path.write_text(json.dumps(ISSUE))
    assert main(["stochastic", str(path)]) == 0
    v = json.loads(capsys.readouterr().out)["validity"]
    assert v["linear_model_valid"] is False and v["confidence"] == 0.95
    assert main(["stochastic", str(path), "--confidence", "0.2"]) == 0
    assert json.loads(capsys.readouterr().out)["validity"]["linear_model_valid"] is True  # P(valid) ~ 0.35
    assert main(["stochastic", str(path), "--confidence", "1"]) == 2
    err = capsys.readouterr().err
    assert "confidence" in err and "less than 1" in err
