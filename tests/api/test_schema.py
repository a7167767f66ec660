"""Every operation of the OpenAPI schema, fuzzed with schemathesis against a running server:
whatever a client sends, the answer is never a 5xx."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings

from .conftest import TOKEN, running_server


def test_no_operation_answers_with_a_server_error(tmp_path):
    with running_server(tmp_path) as live:
        schema = schemathesis.openapi.from_url(live.url + "/openapi.json")
        operations = [result.ok() for result in schema.get_all_operations()]
        assert len(operations) >= 25
        for op in operations:

            @given(case=op.as_strategy())
            @settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
            def check(case):  # type: ignore[no-untyped-def]
                case.headers = {**(case.headers or {}), "Authorization": f"Bearer {TOKEN}"}
                response = case.call(timeout=20)
                assert response.status_code < 500, (case.method, case.path, response.text[:300])

            check()
