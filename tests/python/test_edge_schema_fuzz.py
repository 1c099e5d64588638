"""Schemathesis against the edge server's own /openapi.json: every operation, every parameter,
positive and negative data, undeclared methods; the app's camera is a real camera server on
loopback serving a rendered scene. Checks: no 5xx, the response conforms to the document
(status documented, content type, body schema) and every error is the API's JSON error.
Seeded (derandomize) and bounded (max_examples) so CI runs the same cases in a few seconds."""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterator
from typing import Any

import jsonschema
import pytest
import schemathesis
from edge_fixtures import camera_server, render_scene, shared_model
from flask import Flask
from hypothesis import HealthCheck, settings
from schemathesis.config import SchemathesisConfig
from schemathesis.specs.openapi.checks import positive_data_acceptance

from edge import create_app
from edge.web.openapi import openapi_document

pytestmark = pytest.mark.slow  # about 10 s: a few hundred requests, some run the whole pipeline
TOKEN = "fuzz-token-3f9a"
# EDGE_FUZZ_EXAMPLES=500 for a deeper run by hand; CI runs the same 15 per operation each time
FUZZ_EXAMPLES = int(os.environ.get("EDGE_FUZZ_EXAMPLES", "15"))
FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
# a valid request may still be refused for what the image holds: 404 unknown destination,
# 422 no markers / no drop area; everything else valid must be a 2xx.
# The legacy cameraHostname is any string by the document but must be on the allow-list (which
# /openapi.json does not reveal): its 400 camera_not_allowed is the designed refusal.
ACCEPTED = ["2xx", "404", "422"]
# invalid data must be refused as a client error; 414 is a query string over max_query_bytes
REFUSED = ["400", "401", "404", "405", "413", "414", "422"]
CONFIG = SchemathesisConfig.from_dict(
    {
        "checks": {
            "positive_data_acceptance": {"expected-statuses": ACCEPTED},
            "negative_data_rejection": {"expected-statuses": REFUSED},
        },
        "operations": [
            {
                "include-path": "/AI_Service/compute_deliveryInformation",
                "checks": {"positive_data_acceptance": {"expected-statuses": [*ACCEPTED, "400"]}},
            }
        ],
    }
)
# the document is loaded from a real app's /openapi.json; the cases are sent to the apps below
SCHEMA = schemathesis.openapi.from_wsgi(
    "/openapi.json", create_app({"TESTING": True, "model": shared_model()}), config=CONFIG
)
SEEN: dict[str, dict[str, set[int]]] = {"open": defaultdict(set), "token": defaultdict(set)}
ERROR_SCHEMA = {
    "$ref": "#/components/schemas/Error",
    "components": openapi_document()["components"],
}


@pytest.fixture(scope="module")
def camera() -> Iterator[str]:
    with camera_server([render_scene(3).jpeg]) as url:
        yield url


def _app(camera: str, **cfg: Any) -> Flask:
    return create_app(
        {
            "TESTING": True,
            "model": shared_model(),
            "camera_url": camera,
            "camera_allow_list": [camera.split("//")[1]],
            **cfg,
        }
    )


@pytest.fixture(scope="module")
def app(camera: str) -> Flask:
    return _app(camera)


@pytest.fixture(scope="module")
def token_app(camera: str) -> Flask:
    return _app(camera, api_token=TOKEN)


def assert_design_error(response: Any) -> None:
    """A 4xx/5xx is {"error": {code, message, request_id}} as JSON, its id in X-Request-ID."""
    text = response.content.decode("utf-8", "replace")  # a PNG is not text
    assert "Traceback" not in text and "<html" not in text.lower(), text[:300]
    if response.status_code < 400:
        return
    headers = response.headers  # schemathesis: lower-case name -> list of values
    assert headers.get("content-type", [""])[0].startswith("application/json"), text
    body = response.json()
    jsonschema.validate(body, ERROR_SCHEMA)
    assert body["error"]["request_id"] == headers["x-request-id"][0]


def _label(case: Any) -> str:
    return f"{case.operation.method.upper()} {case.operation.path}"


@SCHEMA.parametrize()
@FUZZ
def test_fuzz_without_token(case: Any, app: Flask) -> None:
    response = case.call(app=app)
    SEEN["open"][_label(case)].add(response.status_code)
    if case.method.upper() == case.operation.method.upper():
        case.validate_response(response, transport_kwargs={"app": app})
    assert_design_error(response)
    assert response.status_code < 500, response.text


@SCHEMA.parametrize()
@FUZZ
def test_fuzz_with_the_token_set_and_not_sent(case: Any, token_app: Flask) -> None:
    """With EDGE_API_TOKEN set, a request without it gets the documented JSON 401 (or 405 for
    an undeclared method; /healthz and /openapi.json stay open)."""
    response = case.call(app=token_app)
    SEEN["token"][_label(case)].add(response.status_code)
    # without the credentials no request is acceptable: that check does not apply here
    case.validate_response(
        response, excluded_checks=[positive_data_acceptance], transport_kwargs={"app": token_app}
    )
    assert_design_error(response)
    assert response.status_code < 500, response.text


def test_the_fuzz_reached_every_operation_and_its_success_path(app: Flask) -> None:
    """Not only refusals: each GET got a 200 and a 4xx; each upload a 4xx; the token run got
    401 everywhere but the open paths."""
    operations = {
        f"{method.upper()} {path}"
        for path, item in openapi_document()["paths"].items()
        for method in item
    }
    assert set(SEEN["open"]) == operations - {"GET /openapi.json"}  # the document itself
    for label, statuses in SEEN["open"].items():
        refused = {s for s in statuses if 400 <= s < 500}
        assert refused, (label, statuses)
        if label.startswith("GET") and "{request_id}" not in label:
            assert 200 in statuses, (label, statuses)
    for label, statuses in SEEN["token"].items():
        if label in ("GET /healthz", "GET /openapi.json"):
            assert 200 in statuses and 401 not in statuses, (label, statuses)
        else:
            assert 401 in statuses and 200 not in statuses, (label, statuses)


def test_after_the_fuzz_a_good_request_still_succeeds(app: Flask) -> None:
    response = app.test_client().get("/v1/delivery")
    assert response.status_code == 200
    assert response.get_json()["destination"] == 2
