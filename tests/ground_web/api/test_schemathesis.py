"""Schemathesis against the service's own OpenAPI schema, over a real socket.

Generated requests never get a 5xx (the only one allowed is the documented 503 for a vehicle
that is offline: none is connected here), answers match their documented schema, status codes
and content types, and invalid requests are refused. One pytest case per operation and
generation mode, a bounded number of examples each.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, given, reject, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode, checks

from ground_web.api.app import create_app
from tests.ground_web.api.conftest import OPERATOR_TOKEN, Ground, make_settings, upload_fence

_SCHEMA = schemathesis.openapi.from_dict(create_app(make_settings(Path("unused"))).openapi())
_OPERATIONS = [result.ok() for result in _SCHEMA.get_all_operations()]  # type: ignore[union-attr]
EXAMPLES = int(os.environ.get("FIELD_SCHEMATHESIS_EXAMPLES", "15"))


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Ground]:
    data_dir = tmp_path_factory.mktemp("schemathesis")
    ground = Ground(data_dir, make_settings(data_dir))
    ground.start()
    upload_fence(ground.client())  # something to list, plan against and delete
    yield ground
    ground.stop()


def _sent_as_generated(case: schemathesis.Case) -> bool:  # type: ignore[type-arg]
    """False for a query parameter whose value is an empty list or object: the HTTP client
    leaves it out, so a negative case reaches the server without what made it invalid (seen:
    ``GET /api/plans`` with ``{"limit": 1, "": []}`` sent as ``?limit=1`` and rightly
    answered, then reported as invalid data accepted)."""
    return not any(value in ([], {}) for value in (case.query or {}).values())


@pytest.mark.parametrize("mode", list(GenerationMode), ids=lambda m: m.value)
@pytest.mark.parametrize("operation", _OPERATIONS, ids=lambda op: f"{op.method.upper()} {op.path}")
def test_no_server_errors(served: Ground, operation: object, mode: GenerationMode) -> None:
    strategy = operation.as_strategy(generation_mode=mode)  # type: ignore[attr-defined]

    @given(strategy)
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        database=None,
    )
    def check(case: schemathesis.Case) -> None:  # type: ignore[type-arg]
        if mode is GenerationMode.NEGATIVE and not _sent_as_generated(case):
            reject()
        response = case.call_and_validate(
            base_url=served.base_url,
            headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"},
            # 5xx is checked below (a 503 for an offline vehicle is documented); schema-valid
            # bodies may still be refused for reasons a schema cannot say (unknown fence id,
            # plan_id together with new parameters).
            excluded_checks=[checks.not_a_server_error, checks.positive_data_acceptance],
        )
        offline = response.status_code == 503 and "offline" in response.text
        assert response.status_code < 500 or offline, (
            f"{case.method} {case.formatted_path} -> {response.status_code}: {response.text[:300]}"
        )

    try:
        check()
    except Unsatisfiable:
        # An operation without parameters or body has no invalid request to generate.
        assert mode is GenerationMode.NEGATIVE
        pytest.skip("no negative requests exist for this operation")
