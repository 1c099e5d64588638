"""Client of the edge server's delivery API (docs/http-api.md): GET /v1/delivery."""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import requests
from urllib3.exceptions import HTTPError, ReadTimeoutError

LOG = logging.getLogger("agv.edge_client")


class EdgeError(RuntimeError):
    """The delivery information could not be obtained; the job must abort safely."""

    def __init__(self, message: str, status: int | None = None, code: str | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.code = code


LOW_CONFIDENCE = "low_confidence"


class LowConfidenceError(EdgeError):
    """The answer is too likely wrong to place anything on: the server's 422 low_confidence, or
    a 200 whose confidence is below the robot's own edge.min_confidence (an older server)."""

    def __init__(
        self,
        message: str,
        status: int,
        confidence: float | None,
        threshold: float | None,
        reasons: Iterable[str] = (),
    ) -> None:
        super().__init__(message, status=status, code=LOW_CONFIDENCE)
        self.confidence = confidence
        self.threshold = threshold
        self.reasons = list(reasons)


@dataclass(frozen=True)
class Delivery:
    """What the edge server says about the next job, in the cell frame."""

    destination: int
    drop_point_x_mm: float
    drop_point_y_mm: float
    radius_mm: float
    confidence: float
    request_id: str


@dataclass(frozen=True)
class EdgeClientConfig:
    """Timeouts and retry policy of the delivery request."""

    connect_timeout_s: float = 1.0
    read_timeout_s: float = 5.0
    attempts: int = 3
    backoff_initial_s: float = 0.2
    backoff_factor: float = 2.0
    # in the simulation, the robot's clock advances by this much per request instead of by the
    # request's wall-clock time (repeatable runs); on hardware the real time passes
    sim_latency_s: float = 0.3
    # nothing is placed on an answer whose confidence is below this, whatever the server says
    min_confidence: float = 0.7
    # the edge server's shared token (its EDGE_API_TOKEN), sent as "Authorization: Bearer";
    # empty: none sent. Kept out of repr so that a logged config does not show it
    api_token: str = field(default="", repr=False)


def auth_headers(api_token: str) -> dict[str, str]:
    """The header that carries the edge server's token (none when the token is empty)."""
    return {"Authorization": f"Bearer {api_token}"} if api_token else {}


RETRY_STATUSES = frozenset({502, 503, 504})
LOW_CONFIDENCE_ASKS = 2  # a low-confidence answer is asked once more: a fresh photo may be better
MAX_ANSWER_BYTES = 1 << 20  # a delivery is a few kB of JSON; more is not one
MAX_HEALTH_BYTES = 1 << 12  # /healthz says ok in a few bytes


class EdgeClient:
    """Asks the edge server for the delivery information, with timeouts and backoff retries.

    Retried: connection failures, timeouts and 502/503/504 (camera or server momentarily
    unavailable). Not retried: 4xx answers (422: the image was understood but holds no usable
    drop area; asking again at once would give the same answer). A low-confidence answer (the
    server's 422 low_confidence, or a 200 below config.min_confidence) is asked once more, for
    a fresh photo; a second one is a LowConfidenceError, and nothing may be placed.
    """

    def __init__(
        self,
        base_url: str,
        config: EdgeClientConfig,
        session: requests.Session | None = None,
        sleep_s: Callable[[float], None] = time.sleep,
    ) -> None:
        self._base_url = base_url.rstrip("/")
        self._config = config
        self._session = session or requests.Session()
        self._session.headers.update(auth_headers(config.api_token))
        self._sleep_s = sleep_s

    def delivery(self, exclude: Iterable[int] = (), destination: int | None = None) -> Delivery:
        """The delivery information for the next job; raises EdgeError after the retries, and
        LowConfidenceError after LOW_CONFIDENCE_ASKS answers that are not confident enough."""
        params: dict[str, str] = {}
        excluded = sorted(set(exclude))
        if excluded:
            params["exclude"] = ",".join(str(k) for k in excluded)
        if destination is not None:
            params["destination"] = str(destination)
        for ask in range(1, LOW_CONFIDENCE_ASKS + 1):
            try:
                return self._confident(self._with_retries(params))
            except LowConfidenceError as error:
                if ask == LOW_CONFIDENCE_ASKS:
                    raise LowConfidenceError(
                        f"not confident enough to place the object, asked {ask} times: {error}",
                        status=error.status or 422,
                        confidence=error.confidence,
                        threshold=error.threshold,
                        reasons=error.reasons,
                    ) from error
                LOG.warning("edge answer not confident enough (%s): asking once more", error)
                self._sleep_s(self._config.backoff_initial_s)
        raise AssertionError("unreachable: the last ask returns or raises")

    def _confident(self, delivery: Delivery) -> Delivery:
        """The delivery, unless its confidence is below the robot's own floor."""
        floor = self._config.min_confidence
        if delivery.confidence < floor:
            raise LowConfidenceError(
                f"edge server {self._base_url} answered destination {delivery.destination} "
                f"with confidence {delivery.confidence:.2f}, below threshold {floor:.2f} "
                f"(the robot's edge.min_confidence; {LOW_CONFIDENCE})",
                status=200,
                confidence=delivery.confidence,
                threshold=floor,
            )
        return delivery

    def _with_retries(self, params: dict[str, str]) -> Delivery:
        """One answer, retried on the transient failures with backoff."""
        delay_s = self._config.backoff_initial_s
        last_error = EdgeError("no attempt made")
        for attempt in range(1, self._config.attempts + 1):
            try:
                return self._request_once(params)
            except EdgeError as error:
                last_error = error
                if error.status is not None and error.status not in RETRY_STATUSES:
                    raise
            if attempt < self._config.attempts:
                self._sleep_s(delay_s)
                delay_s *= self._config.backoff_factor
        raise EdgeError(
            f"edge server gave no delivery information after {self._config.attempts} "
            f"attempts: {last_error}",
            status=last_error.status,
            code=last_error.code,
        )

    def healthy(self) -> bool:
        """True when GET /healthz answers 200, whole and small, within the connect timeout."""
        url = f"{self._base_url}/healthz"
        timeout_s = self._config.connect_timeout_s
        deadline_s = time.monotonic() + timeout_s
        try:
            with self._session.get(url, timeout=timeout_s, stream=True) as answer:
                read_bounded(url, answer, MAX_HEALTH_BYTES, deadline_s)
        except (requests.RequestException, EdgeError):
            return False
        return answer.status_code == 200

    def _request_once(self, params: dict[str, str]) -> Delivery:
        url = f"{self._base_url}/v1/delivery"
        timeout = (self._config.connect_timeout_s, self._config.read_timeout_s)
        deadline_s = time.monotonic() + sum(timeout)  # the whole answer, not each chunk
        try:
            with self._session.get(url, params=params, timeout=timeout, stream=True) as answer:
                status = answer.status_code
                body = read_bounded(url, answer, MAX_ANSWER_BYTES, deadline_s)
        except requests.Timeout as error:
            raise EdgeError(f"edge server {url} timed out ({error.__class__.__name__})") from error
        except requests.ConnectionError as error:
            raise EdgeError(f"edge server {url} unreachable") from error
        except requests.RequestException as error:
            raise EdgeError(f"edge server {url} failed: {error.__class__.__name__}") from error
        if status != 200:
            raise _error_from_answer(url, status, body)
        return _parse_delivery(url, body)


def read_bounded(
    url: str, answer: requests.Response, max_bytes: int, deadline_s: float | None = None
) -> bytes:
    """The (streamed) answer's body; EdgeError code too_large once it grows past max_bytes,
    code timeout once time.monotonic() passes deadline_s (a server dripping bytes slowly)."""
    chunks: list[bytes] = []
    total = 0
    while True:
        if deadline_s is not None:
            _wait_at_most(url, answer, deadline_s - time.monotonic())
        try:  # read1: whatever one receive gives, so the deadline is checked between receives
            chunk = answer.raw.read1(1 << 14, decode_content=True)
        except (TimeoutError, ReadTimeoutError) as error:
            raise _timeout_error(url, answer) from error
        except HTTPError as error:  # reset, cut short, undecodable: what iter_content wrapped
            raise EdgeError(
                f"edge server {url} broke off its answer: {error.__class__.__name__}",
                status=answer.status_code,
                code="broken",
            ) from error
        if not chunk:
            return b"".join(chunks)
        total += len(chunk)
        if total > max_bytes:
            raise EdgeError(
                f"edge server {url} sent more than {max_bytes} bytes",
                status=answer.status_code,
                code="too_large",
            )
        chunks.append(chunk)


def _wait_at_most(url: str, answer: requests.Response, remaining_s: float) -> None:
    """The next receive waits no longer than remaining_s; EdgeError when none is left."""
    if remaining_s <= 0.0:
        raise _timeout_error(url, answer)
    sock = getattr(getattr(answer.raw, "connection", None), "sock", None)
    if sock is not None:
        sock.settimeout(remaining_s)


def _timeout_error(url: str, answer: requests.Response) -> EdgeError:
    return EdgeError(
        f"edge server {url} timed out sending its answer", status=answer.status_code, code="timeout"
    )


def _error_from_answer(url: str, status: int, body: bytes) -> EdgeError:
    """An EdgeError carrying the server's own error code and message when it sent JSON (a
    LowConfidenceError, with the confidence and the threshold, for a low_confidence)."""
    code, message = "http_error", body[:200].decode("utf-8", errors="replace")
    try:
        error = json.loads(body)["error"]
        code, message = str(error["code"]), str(error["message"])
    except (ValueError, KeyError, TypeError):
        pass  # not our JSON error body (a proxy's page, say): keep its first 200 characters
    if code == LOW_CONFIDENCE:
        return _low_confidence(url, status, error, message)
    return EdgeError(
        f"edge server {url} answered {status} {code}: {message}",
        status=status,
        code=code,
    )


def _low_confidence(url: str, status: int, error: Any, message: str) -> LowConfidenceError:
    """The server's 422 low_confidence, with its confidence, threshold and reasons."""
    confidence, threshold = _number(error.get("confidence")), _number(error.get("threshold"))
    reasons = [
        f"{r.get('feature')} {r.get('value')} (typically {r.get('typical')})"
        for r in error.get("reasons") or []
        if isinstance(r, dict)
    ]
    said = f"confidence {confidence:.2f}" if confidence is not None else "confidence unknown"
    below = f"below threshold {threshold:.2f}" if threshold is not None else "below threshold"
    return LowConfidenceError(
        f"edge server {url} answered {status} {LOW_CONFIDENCE}: {said} {below}"
        + (f" ({'; '.join(reasons)})" if reasons else f": {message}"),
        status=status,
        confidence=confidence,
        threshold=threshold,
        reasons=reasons,
    )


def _number(value: Any) -> float | None:
    """A finite float, or None for anything else."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _parse_delivery(url: str, data: bytes) -> Delivery:
    """The Delivery in a 200 answer's body; a malformed body is an EdgeError, not a crash."""
    try:
        body: Any = json.loads(data)
        point = body["drop_point_mm"]
        return Delivery(
            destination=int(body["destination"]),
            drop_point_x_mm=float(point["x"]),
            drop_point_y_mm=float(point["y"]),
            radius_mm=float(body.get("radius_mm", 0.0)),
            confidence=float(body.get("confidence", 0.0)),
            request_id=str(body.get("request_id", "")),
        )
    except (ValueError, KeyError, TypeError) as error:
        raise EdgeError(
            f"edge server {url} sent a malformed delivery: {error!r}", status=200, code="malformed"
        ) from error
