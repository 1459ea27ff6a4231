"""The OpenAPI document: openapi/openapi.json is the app's own; schemathesis finds no server error and
no response that departs from the document."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from redis import Redis
from schemathesis.config import SchemathesisConfig
from schemathesis.specs.openapi.checks import positive_data_acceptance

from app.main import create_app
from service.config import Settings

from .conftest import TEST_REDIS_URL
from .utils import FAST, ROOT, Workers

# the fast loop (-m "not slow") leaves these out: schemathesis over every operation: about 80 s
pytestmark = pytest.mark.slow


def test_openapi_json_is_up_to_date():
    spec = importlib.util.spec_from_file_location("export_openapi", ROOT / "scripts" / "export_openapi.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.OUT.read_text() == module.render(), "stale: run python scripts/export_openapi.py"


# collected at import, so it cannot take fixtures: the app points at the test Redis itself and the
# module fixture below flushes it around the run and starts the worker that computes the analyses'
# cache misses (service.deferred), waited for as long as schemathesis' own limit, so that none is a 503.
# API keys are set, as in a deployment, so that the authentication checks (ignored_auth,
# missing_required_header) test the real thing.
KEY = "schemathesis-key"
APP_SETTINGS = Settings(redis_url=TEST_REDIS_URL, api_keys=KEY, sync_wait_s=60, **FAST)
APP = create_app(APP_SETTINGS)

#: The suite's bound on work (the full run is scripts/schemathesis, which keeps every phase): the coverage
#: phase sends every boundary the schema defines, about 210 schema-valid vehicles each to the two sensitivity
#: operations, and each is a fresh 2 s analysis (10 min per operation on a loaded CI machine). Here those two
#: take the coverage phase's invalid cases (cheap: refused before any analysis) and 12 generated cases
#: beside them; the same boundary vehicles go through the linear model in the suite by POST /vehicle,
#: /analysis/modes and /analysis/critical-speed, whose coverage phase stays whole.
#: A negative case may be a body over RAILDYN_MAX_BODY_BYTES (20001 points in each of four profile tables:
#: 19.7 MB), refused with 413 before it is read: a rejection too (schemathesis.toml says the same).
REJECTED = ["400", "401", "403", "404", "405", "406", "409", "413", "415", "422", "428", "429", "5xx"]
SUITE_CONFIG = {"checks": {"negative_data_rejection": {"expected-statuses": REJECTED}}, "operations": [{
    "include-name": ["POST /analysis/sensitivity", "POST /analysis/sensitivity/tornado.{fmt}"],
    "phases": {"coverage": {"generation": {"mode": "negative"}}}}]}
schema = schemathesis.openapi.from_asgi("/openapi.json", APP, config=SchemathesisConfig.from_dict(SUITE_CONFIG))


@pytest.fixture(scope="module", autouse=True)
def _flushed(redis_url: str) -> Iterator[None]:
    conn = Redis.from_url(redis_url)
    conn.flushdb()
    workers = Workers(APP_SETTINGS)
    workers.start(1, "--queues", APP_SETTINGS.sync_queue)  # the analyses only: scenarios stay queued, as before
    yield
    workers.stop_all()
    conn.flushdb()
    conn.close()


#: Every default check of schemathesis runs but one, with the reason (docs/service.md, "Schemathesis"):
#: - positive_data_acceptance: the API has rules JSON Schema cannot state (an increasing x_m, the sample
#:   budget duration_s x sample_rate_hz, the work budget, the linear model below its critical speed,
#:   relations between vehicle parameters), so some schema-valid requests are rightly refused with 422/413;
#:   scripts/schemathesis runs it, relaxed and counted (schemathesis.toml).
EXCLUDED = [positive_data_acceptance]


@schema.parametrize()
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])
def test_no_server_errors_and_responses_match_the_schema(case):
    # the read time-out of scripts/schemathesis: a cache miss waits for the worker's job (service.deferred)
    case.call_and_validate(headers={"Authorization": f"Bearer {KEY}"}, excluded_checks=EXCLUDED, timeout=60)
