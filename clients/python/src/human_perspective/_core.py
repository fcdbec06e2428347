"""The part of the client that does no I/O, shared by `Client` and `AsyncClient`: a call
(one API request, validated against the route table, and how to read its answer), the
retry policy, error answers as exceptions, and the event stream's parsing.

The two clients differ only in how they send a call and wait: each has a short loop over
what is here.
"""

from __future__ import annotations

import json
import math
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import datetime, timezone
from email.utils import parsedate_to_datetime
from typing import Any, Generic, TypeVar
from urllib.parse import quote

import httpx

from ._inputs import Part
from ._routes import ROUTES, Route
from .errors import ApiError, EventStreamError, WaitTimeout, problem_error
from .resources import TrainingEvent, TrainingJob, TrainingProgress

T = TypeVar("T")

#: The service's longest `?wait=` (seconds).
MAX_WAIT_SECS = 25
_NO_BODY = object()


@dataclass
class Call(Generic[T]):
    """One request of the API and how its answer is read. Built once; its retries send the
    same request again (same `Idempotency-Key`)."""

    route: Route
    decode: Callable[[httpx.Response], T]
    path: str
    query: dict[str, str] = field(default_factory=dict)
    json: Any = _NO_BODY
    data: dict[str, str | list[str]] = field(default_factory=dict)
    files: list[tuple[str, Part]] = field(default_factory=list)
    headers: dict[str, str] = field(default_factory=dict)

    def request(self, http: httpx.Client | httpx.AsyncClient) -> httpx.Request:
        """The request, built anew for each attempt (a multipart body's boundary may change;
        the service's idempotency fingerprint ignores it)."""
        if self.files:
            content: dict[str, Any] = {"data": self.data, "files": self.files}
        elif self.json is not _NO_BODY:
            content = {"json": self.json}
        else:
            content = {}
        return http.build_request(
            self.route.method,
            self.path,
            params=self.query or None,
            headers=self.headers,
            **content,
        )


def call(
    operation: str,
    decode: Callable[[httpx.Response], T],
    *,
    id: str | None = None,
    query: Mapping[str, Any] | None = None,
    json: Any = _NO_BODY,
    data: Mapping[str, str | list[str] | None] | None = None,
    files: list[tuple[str, Part]] | None = None,
    idempotency_key: str | None = None,
) -> Call[T]:
    """A call of `operation` (an `operationId` of the route table). Query parameters that
    are None are left out; any the table does not list for the route is a bug here, refused
    before anything is sent."""
    route = ROUTES[operation]
    given = {k: v for k, v in (query or {}).items() if v is not None}
    unknown = sorted(set(given) - set(route.query))
    if unknown:
        raise ValueError(f"{operation} takes no query parameter {', '.join(unknown)}")
    path = route.path
    if "{id}" in path:
        if id is None:
            raise ValueError(f"{operation} needs an id")
        # Quoted whole: an id such as `../x` names nothing rather than another route.
        path = path.replace("{id}", quote(str(id), safe=""))
    headers = {}
    if route.idempotent:
        headers["Idempotency-Key"] = idempotency_key or str(uuid.uuid4())
    return Call(
        route=route,
        decode=decode,
        path=path,
        query={k: text(v) for k, v in given.items()},
        json=json,
        data={k: v for k, v in (data or {}).items() if v is not None},
        files=list(files or ()),
        headers=headers,
    )


def text(value: Any) -> str:
    """A query or form value as the service parses it (a sequence: comma-separated)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return ",".join(str(v) for v in value)
    return str(value)


@dataclass(frozen=True)
class RetryPolicy:
    """Bounded retries of answers that say "later": `429` and `503`.

    At most `max_retries` more attempts; each waits the answer's `Retry-After` (seconds or an
    HTTP date), or `backoff`·2ⁿ seconds without one. A `Retry-After` longer than `max_wait`
    is not waited for: the error is raised at once, its `retry_after` saying when to come
    back. Every call may be repeated: the creating POSTs carry an `Idempotency-Key`, the
    others are reads, idempotent (cancel) or compute only (renders, fits).

    A request that got no answer is retried alike (backoff only) when repeating it is safe:
    always when the connection was never made, and otherwise for calls that change nothing
    twice (reads, cancel, renders, and the creating calls by their `Idempotency-Key`).
    """

    max_retries: int = 3
    max_wait: float = 30.0
    backoff: float = 0.5
    statuses: frozenset[int] = frozenset({429, 503})

    def delay(self, response: httpx.Response, attempt: int) -> float | None:
        """Seconds to wait before attempt `attempt + 1`, or None to stop here."""
        if response.status_code not in self.statuses or attempt >= self.max_retries:
            return None
        after = retry_after(response.headers)
        if after is None:
            return self.backoff_secs(attempt)
        return max(after, 0.0) if after <= self.max_wait else None

    def backoff_secs(self, attempt: int) -> float:
        """The wait before attempt `attempt + 1` when the answer names none."""
        return min(self.backoff * 2.0**attempt, self.max_wait)

    def delay_after_error(
        self, error: httpx.TransportError, call: Call[Any], attempt: int
    ) -> float | None:
        """Seconds to wait before trying `call` again after `error` (no answer came), or
        None to raise it."""
        if attempt >= self.max_retries:
            return None
        never_sent = isinstance(error, (httpx.ConnectError, httpx.ConnectTimeout))
        if not (never_sent or call.route.repeatable):
            return None
        return self.backoff_secs(attempt)


def retry_after(headers: httpx.Headers) -> float | None:
    """`Retry-After` in seconds: a number, or an HTTP date from now."""
    value = headers.get("retry-after")
    if value is None:
        return None
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = parsedate_to_datetime(value)
        except (TypeError, ValueError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=timezone.utc)
        seconds = (when - datetime.now(timezone.utc)).total_seconds()
    return seconds if math.isfinite(seconds) else None


def raise_for_status(response: httpx.Response) -> None:
    """Raises the typed error of an error answer (its body must have been read)."""
    if response.status_code < 400:
        return
    raise problem_error(
        response.status_code,
        response.reason_phrase,
        response.content,
        retry_after=retry_after(response.headers),
        method=response.request.method,
        url=str(response.request.url),
    )


# --- Training jobs: waiting and the event stream ---------------------------------------


class Waiter:
    """`job.wait(timeout)`'s schedule: long polls of at most `MAX_WAIT_SECS`, until the job
    has ended or the deadline has passed."""

    def __init__(self, timeout: float | None, max_poll_secs: int = MAX_WAIT_SECS) -> None:
        self.deadline = None if timeout is None else time.monotonic() + timeout
        self.max_poll_secs = max(1, min(MAX_WAIT_SECS, max_poll_secs))

    def shorter(self, error: ApiError, wait: int) -> bool:
        """After a `400` to a poll of `wait` s: a server with a shorter request timeout takes
        shorter polls (its limit is `request timeout − 1`), so halve them, down to 1 s.
        False: the error is another, or polls are as short as they go."""
        if error.status != 400 or "wait" not in error.detail or wait <= 1:
            return False
        self.max_poll_secs = max(1, wait // 2)
        return True

    def next_wait(self, job: TrainingJob) -> int:
        """The `wait` of the next poll; raises `WaitTimeout` once past the deadline."""
        if self.deadline is None:
            return self.max_poll_secs
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise WaitTimeout(
                f"training job {job.id} is still {job.status} "
                f"({job.progress:.0%}) after the wait's timeout"
            )
        # At least a second, so a short remainder does not turn into a busy loop.
        return max(1, min(self.max_poll_secs, math.ceil(left)))


def max_poll_secs(timeout: float | httpx.Timeout | None) -> int:
    """The longest poll a client's read timeout lets through (a second to spare)."""
    read = timeout.read if isinstance(timeout, httpx.Timeout) else timeout
    return MAX_WAIT_SECS if read is None else max(1, min(MAX_WAIT_SECS, math.floor(read) - 1))


@dataclass
class SseEvent:
    event: str
    data: str
    id: str | None


class SseParser:
    """Server-Sent Events, line by line (the WHATWG rules the service's stream needs)."""

    def __init__(self) -> None:
        self._event = ""
        self._data: list[str] = []
        self._id: str | None = None

    def line(self, line: str) -> SseEvent | None:
        """Feeds one line (without its end); returns an event when a blank line ends one."""
        if not line:
            event = None
            if self._data:
                event = SseEvent(self._event or "message", "\n".join(self._data), self._id)
            self._event, self._data = "", []
            return event
        if line.startswith(":"):
            return None  # a comment: the keep-alive
        name, _, value = line.partition(":")
        if value.startswith(" "):
            value = value[1:]
        if name == "event":
            self._event = value
        elif name == "data":
            self._data.append(value)
        elif name == "id":
            self._id = value
        return None


class EventFollower:
    """Follows a job's events across streams. The service ends a stream after its time
    bound (`event: timeout`): the client opens another, however long the job runs (the
    streams end with it). A stream that ends otherwise before `end` (the server stopped, a
    proxy cut it, the network failed) is reopened at most `max_reconnects` times."""

    def __init__(self, max_reconnects: int) -> None:
        self.max_reconnects = max_reconnects
        self.reconnects = 0
        self.ended = False
        self._timed_out = False
        self._parser = SseParser()

    def feed(self, line: str) -> TrainingEvent | None:
        sse = self._parser.line(line)
        if sse is None:
            return None
        if sse.event == "progress":
            progress = TrainingProgress.from_json(json.loads(sse.data))
            return TrainingEvent("progress", progress, None, sse.id)
        if sse.event == "end":
            self.ended = True
            job = TrainingJob.from_json(json.loads(sse.data))
            return TrainingEvent("end", job.training_progress, job, sse.id)
        if sse.event == "error":
            problem = json.loads(sse.data)
            status = int(problem.get("status", 500)) if isinstance(problem, dict) else 500
            raise problem_error(status, "event stream error", sse.data.encode())
        if sse.event == "timeout":
            self._timed_out = True  # the stream's bound: it closes, and is reopened
        # Events a newer server may add are skipped.
        return None

    def reconnect(self, error: Exception | None = None) -> None:
        """Called when a stream closed before `end` (`error`: how it failed, if it did):
        raises once the unexpected closes are used up."""
        self._parser = SseParser()
        if self._timed_out and error is None:
            self._timed_out = False
            return
        self._timed_out = False
        self.reconnects += 1
        if self.reconnects > self.max_reconnects:
            why = f" (last: {error})" if error is not None else ""
            raise EventStreamError(
                f"the event stream closed {self.reconnects} times before the job ended{why}"
            ) from error
