"""The OpenAPI schema documents what the server really answers, as schemathesis checks it
against a running server with every check it has (status codes, content types, bodies and
headers as documented; schema-violating data refused and schema-valid data accepted; 405 with
``Allow`` for an undocumented method; 401 without the operator token; a missing required header
refused; a deleted resource gone and a created one there).

Schemathesis' engine runs the phases as ``st run`` does, in two tests on fresh servers: every
operation on its own (its examples, its coverage cases — boundary values, missing and wrong
parameters, unsupported methods, missing auth — and generated data), then the stateful phase:
the state machine built from the schema (``schema.as_state_machine()``), calls in sequences
along the links schemathesis infers plus :data:`LINKS`. The engine runs the machine rather than
Hypothesis alone because the server keeps its state from one scenario to the next: a replay
never meets the same server, which Hypothesis alone reports as a Flaky error. The robot is the
embedded simulator: starting runs, e-stops and driving are fine.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import schemathesis
from schemathesis.config import SchemathesisConfig
from schemathesis.engine import events

from .conftest import TOKEN, Heartbeat, running_server

#: A capture averages this many GNSS readings at most here (10 Hz: 0.3 s, not up to 60 s).
CAPTURE_SAMPLES = 3

#: Schemathesis' configuration (``schemathesis.toml``'s format); ``{unit}`` turns on the
#: examples, coverage and fuzzing phases, ``{stateful}`` the stateful one. A fixed seed: the
#: same cases every run.
CONFIG = """
seed = 1
base-url = "{url}"
request-timeout = 40
workers = 1

[auth.openapi.operator]
bearer = "{token}"

[generation]
database = "none"
max-examples = 25

[phases.examples]
enabled = {unit}
[phases.coverage]
enabled = {unit}
[phases.fuzzing]
enabled = {unit}
[phases.stateful]
enabled = {stateful}
max-steps = 20
generation.max-examples = 100

# positive_data_acceptance: a schema-valid request is accepted, or refused only for what a
# schema cannot say (a drawn id that does not exist: 404; the robot's state: 409) — and, where
# the answer depends on more than the request's shape, 422:

# a field file's content (GeoJSON, KML, TASKDATA or the folder's text) is no JSON Schema
[[operations]]
include-name = "POST /api/fields"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

# an edited boundary's geometry (a ring that does not cross itself, a headland deep enough for
# the turns) is no JSON Schema either
[[operations]]
include-name = "POST /api/fields/{{field_id}}/preview"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

[[operations]]
include-name = "POST /api/fields/{{field_id}}/versions"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

# the simulator places the robot within 10 km of the field's origin, which a schema cannot know
[[operations]]
include-name = "POST /api/sim/place"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

# a complete survey's points may still not make a field (all captured at one spot)
[[operations]]
include-name = "POST /api/surveys/{{name}}/field"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

# whether the route fits the robot (the contour swept along every pass and turn) depends on
# the field's geometry, the first turn and the passes, which no schema can say
[[operations]]
include-name = "POST /api/runs"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

[[operations]]
include-name = "GET /api/fields/{{field_id}}/route"
checks.positive_data_acceptance.expected-statuses = ["2xx", 401, 404, 409, 422]

# negative_data_rejection: any POST to the e-stop engages it, whatever its body — a body the
# schema does not describe (not an object, not JSON) is still a 200
[[operations]]
include-name = "POST /api/estop"
checks.negative_data_rejection.expected-statuses = [200]
"""

#: Links the inference does not find, as (source, status, target, parameters, request body):
#: a started run into its controls, a field into a run, a survey's next point into a capture.
LINKS: list[tuple[str, str, str, dict[str, str], dict[str, str] | None]] = [
    *(
        ("POST /api/runs", "201", target, {"path.run_id": "$response.body#/id"}, None)
        for target in (
            "POST /api/runs/{run_id}/pause",
            "POST /api/runs/{run_id}/resume",
            "POST /api/runs/{run_id}/stop",
            "GET /api/runs/{run_id}",
            "GET /api/runs/{run_id}/events",
        )
    ),
    (
        "GET /api/fields",
        "200",
        "GET /api/fields/{field_id}",
        {"path.field_id": "$response.body#/0/id"},
        None,
    ),
    ("GET /api/fields", "200", "POST /api/runs", {}, {"field_id": "$response.body#/0/id"}),
    ("POST /api/fields", "201", "POST /api/runs", {}, {"field_id": "$response.body#/id"}),
    (
        "POST /api/surveys/{name}/field",
        "201",
        "POST /api/runs",
        {},
        {"field_id": "$response.body#/id"},
    ),
    *(
        (
            source,
            status,
            "POST /api/surveys/{name}/points/{label}",
            {"path.name": "$response.body#/name", "path.label": "$response.body#/next"},
            None,
        )
        for source, status in (
            ("POST /api/surveys", "201"),
            ("POST /api/surveys/{name}/points/{label}", "200"),
        )
    ),
    (
        "POST /api/surveys/{name}/points/{label}",
        "200",
        "POST /api/surveys/{name}/field",
        {"path.name": "$response.body#/name"},
        None,
    ),
]


def _with_links(spec: dict[str, Any]) -> dict[str, Any]:
    """The schema with :data:`LINKS` added to its responses."""
    for source, status, target, parameters, body in LINKS:
        method, path = source.split(" ", 1)
        target_method, target_path = target.split(" ", 1)
        pointer = target_path.replace("~", "~0").replace("/", "~1")
        link: dict[str, Any] = {"operationRef": f"#/paths/{pointer}/{target_method.lower()}"}
        if parameters:
            link["parameters"] = parameters
        if body:
            link["requestBody"] = body
        response = spec["paths"][path][method.lower()]["responses"][status]
        response.setdefault("links", {})[target] = link
    return spec


def _schema(url: str, *, stateful: bool) -> Any:
    config = CONFIG.format(
        url=url, token=TOKEN, unit=str(not stateful).lower(), stateful=str(stateful).lower()
    )
    spec = httpx.get(url + "/openapi.json").raise_for_status().json()
    schema = schemathesis.openapi.from_dict(
        _with_links(spec), config=SchemathesisConfig.from_str(config)
    )

    @schema.hook("map_case")
    def few_capture_samples(context: Any, case: Any) -> Any:
        # A capture waits for its samples at the GNSS rate (10 by default, up to 600): keep a
        # valid count small (an invalid one stays as drawn).
        body = case.body
        if case.operation.label == "POST /api/surveys/{name}/points/{label}" and isinstance(
            body, dict
        ):
            samples = body.get("samples", 10)
            # 392.0 is a count too
            counted = type(samples) in (int, float) and samples == int(samples)
            if counted and CAPTURE_SAMPLES < samples <= 600:
                case.body = {**body, "samples": CAPTURE_SAMPLES}
        return case

    return schema


@dataclass
class Findings:
    """What an engine run found."""

    failures: list[str] = field(default_factory=list)
    operations: set[str] = field(default_factory=set)
    scenarios: int = 0

    def report(self) -> str:
        return f"{len(self.failures)} failures:\n\n" + "\n\n".join(sorted(self.failures))


def _run(schema: Any) -> Findings:
    """Run schemathesis' engine (what ``st run`` runs) over the schema: every failure of every
    check, one text each."""
    run = Findings()
    for event in schemathesis.engine.from_schema(schema).execute():
        if isinstance(event, events.ScenarioFinished):
            run.scenarios += 1
            for case in event.recorder.cases.values():
                run.operations.add(case.value.operation.label)
            for checks in event.recorder.checks.values():
                for check in checks:
                    info = check.failure_info
                    if info is not None and info.failure:
                        text = f"{info.failure.operation} [{check.name}] {info.failure.title}"
                        run.failures.append(f"{text}\n{info.failure.message}\n{info.code_sample}")
        elif isinstance(event, events.NonFatalError):
            run.failures.append(f"{event.label}: {event.info.title}: {event.info.message}")
        elif isinstance(event, events.FatalError):
            raise event.exception
        elif isinstance(event, events.EngineFinished):
            run.failures += [f"{f.operation}: {f.title}\n{f.message}" for f in event.failures]
    run.failures = sorted(set(run.failures))
    return run


def test_every_operation_answers_as_its_schema_says(tmp_path: Path) -> None:
    with running_server(tmp_path) as live:
        run = _run(_schema(live.url, stateful=False))
    assert len(run.operations) >= 36, sorted(run.operations)
    assert not run.failures, run.report()


def test_call_sequences_along_the_links_answer_as_the_schema_says(tmp_path: Path) -> None:
    # An operator's heartbeat keeps a started run driving, for its pause, resume and stop.
    with running_server(tmp_path) as live, Heartbeat(live):
        run = _run(_schema(live.url, stateful=True))
    # Sequences ran, through most operations (which ones depends on what the robot did).
    assert run.scenarios >= 10 and len(run.operations) >= 15, sorted(run.operations)
    assert not run.failures, run.report()
