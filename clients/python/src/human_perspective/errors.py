"""What the client raises: the service's RFC 9457 problem documents as typed exceptions."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .resources import TrainingJob


class HumanPerspectiveError(Exception):
    """Everything this client raises on purpose (network errors stay `httpx`'s)."""


class ApiError(HumanPerspectiveError):
    """An error answer of the service: its problem document's fields.

    `status` is the HTTP status, `title` its reason phrase, `detail` what exactly is wrong
    (the field, the value, the limit), `type` the problem type (`about:blank`).
    `retry_after` is the `Retry-After` header in seconds when the answer had one.
    """

    status: int
    title: str
    detail: str
    type: str
    retry_after: float | None

    def __init__(
        self,
        status: int,
        title: str,
        detail: str,
        type: str = "about:blank",
        *,
        retry_after: float | None = None,
        method: str | None = None,
        url: str | None = None,
    ) -> None:
        self.status = status
        self.title = title
        self.detail = detail
        self.type = type
        self.retry_after = retry_after
        self.method = method
        self.url = url
        where = f" ({method} {url})" if method and url else ""
        super().__init__(f"{status} {title}: {detail}{where}")


class BadRequest(ApiError):
    """400: a malformed request or parameter (an angle out of range, an unknown field)."""


class Unauthorized(ApiError):
    """401: no bearer token, or the wrong one (`detail` tells which)."""


class NotFound(ApiError):
    """404: no such mesh, job or model."""


class MethodNotAllowed(ApiError):
    """405."""


class RequestTimeout(ApiError):
    """408: the request took longer than the server's request timeout."""


class Conflict(ApiError):
    """409: the resource's state does not allow it (delete a running job, a mesh in use)."""


class PayloadTooLarge(ApiError):
    """413: a body over the server's limit."""


class UnsupportedMediaType(ApiError):
    """415: the body is not of the type the route reads."""


class UnprocessableEntity(ApiError):
    """422: well-formed but invalid content (mesh, sketch, camera, config, model file)."""


class TooManyRequests(ApiError):
    """429: the queue or a share of the server is full; repeat after `retry_after`."""


class ServerError(ApiError):
    """5xx."""


class ServiceUnavailable(ServerError):
    """503: not ready, shutting down, or the database does not answer."""


class InsufficientStorage(ServerError):
    """507: the server's storage is full; nothing was stored."""


_BY_STATUS: dict[int, type[ApiError]] = {
    400: BadRequest,
    401: Unauthorized,
    404: NotFound,
    405: MethodNotAllowed,
    408: RequestTimeout,
    409: Conflict,
    413: PayloadTooLarge,
    415: UnsupportedMediaType,
    422: UnprocessableEntity,
    429: TooManyRequests,
    503: ServiceUnavailable,
    507: InsufficientStorage,
}


def error_class(status: int) -> type[ApiError]:
    """The exception class for an error status."""
    if status in _BY_STATUS:
        return _BY_STATUS[status]
    return ServerError if status >= 500 else ApiError


def problem_error(
    status: int,
    reason: str,
    body: bytes,
    *,
    retry_after: float | None = None,
    method: str | None = None,
    url: str | None = None,
) -> ApiError:
    """The exception for an error answer. A body that is no problem document (a proxy's
    page) still gives the status and the start of the body as `detail`."""
    fields: Any = None
    try:
        fields = json.loads(body)
    except ValueError:
        fields = None
    if not isinstance(fields, dict):
        fields = {"detail": body[:500].decode("utf-8", "replace").strip()}

    def string(name: str, default: str) -> str:
        value = fields.get(name)
        return value if isinstance(value, str) and value else default

    # The HTTP status decides, so the class and `status` always agree (a proxy's JSON may
    # carry a `status` of its own).
    return error_class(status)(
        status,
        string("title", reason),
        string("detail", ""),
        string("type", "about:blank"),
        retry_after=retry_after,
        method=method,
        url=url,
    )


class TrainingFailed(HumanPerspectiveError):
    """The job ended without a model (`failed` or `cancelled`); `job.error` says why."""

    def __init__(self, job: TrainingJob) -> None:
        self.job = job
        why = f": {job.error}" if job.error else ""
        super().__init__(f"training job {job.id} {job.status}{why}")


class WaitTimeout(HumanPerspectiveError, TimeoutError):
    """The job had not ended when the client stopped waiting (the job goes on)."""


class EventStreamError(HumanPerspectiveError):
    """A training job's event stream ended in a way the client cannot follow on from."""
