"""What a real server cannot be made to do on demand, against `httpx.MockTransport`: the
retries' waits and bounds, `Retry-After` as a date, answers that are no problem document,
event streams that end early; and the inputs' conversions."""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Iterator
from email.utils import format_datetime
from datetime import datetime, timedelta, timezone

import httpx
import numpy as np
import pytest
from PIL import Image

import human_perspective._async as async_module
import human_perspective._sync as sync_module
from human_perspective import (
    AsyncClient,
    BadRequest,
    Client,
    EventStreamError,
    Mesh,
    NotFound,
    RetryPolicy,
    ServerError,
    ServiceUnavailable,
    TooManyRequests,
    TrainingJob,
    WaitTimeout,
)
from human_perspective._core import EventFollower, SseParser
from human_perspective._inputs import mesh_part, obj_text, sketch_part

MESH = {
    "id": "ab" * 32,
    "bytes": 10,
    "vertices": 3,
    "faces": 1,
    "file_name": "mesh.obj",
    "up_axis": "+y",
    "created_at": "2026-12-17T11:44:41.123Z",
}


def job(status: str = "queued", **fields: object) -> dict[str, object]:
    return {
        "id": "7f1c2e9a-0000-4000-8000-000000000001",
        "name": None,
        "status": status,
        "mesh_id": "ab" * 32,
        "stage": None,
        "progress": 1.0 if status == "succeeded" else 0.0,
        "loss": None,
        "iteration": None,
        "iterations": None,
        "loss_terms": None,
        "attempts": 0,
        "error": None,
        "model_id": None,
        "training_seconds": 0.0,
        "created_at": "2026-12-17T11:44:41.123Z",
        "started_at": None,
        "finished_at": None,
        "updated_at": "2026-12-17T11:44:41.123Z",
        **fields,
    }


def problem(status: int, title: str, detail: str, **headers: str) -> httpx.Response:
    body = {"type": "about:blank", "title": title, "status": status, "detail": detail}
    return httpx.Response(
        status,
        json=body,
        headers={"content-type": "application/problem+json", **headers},
    )


Handler = Callable[[httpx.Request], httpx.Response]


def scripted(answers: list[httpx.Response], seen: list[httpx.Request]) -> Handler:
    """Answers the requests in order, remembering them."""
    queue = iter(answers)

    def handle(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return next(queue)

    return handle


@pytest.fixture
def sleeps(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """The retries' waits, recorded instead of slept."""
    waited: list[float] = []
    monkeypatch.setattr(sync_module, "_sleep", waited.append)

    async def record(seconds: float) -> None:
        waited.append(seconds)

    monkeypatch.setattr(async_module, "_sleep", record)
    return waited


def test_429_and_503_are_retried_with_the_same_key_after_retry_after(sleeps: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [
        problem(429, "Too Many Requests", "the queue is full", **{"retry-after": "2"}),
        problem(503, "Service Unavailable", "the database does not answer"),
        httpx.Response(201, json=MESH),
    ]
    with Client("http://hp.test", transport=httpx.MockTransport(scripted(answers, seen))) as hp:
        mesh = hp.upload_mesh(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert mesh.id == MESH["id"]
    # Retry-After when given, else the backoff (0.5 s, then doubling).
    assert sleeps == [2.0, 1.0]
    keys = [r.headers["idempotency-key"] for r in seen]
    assert len(keys) == 3 and len(set(keys)) == 1
    # Each attempt sends the whole form again.
    assert all(b"f 1 2 3" in r.read() for r in seen)


def test_retries_are_bounded(sleeps: list[float]) -> None:
    seen: list[httpx.Request] = []
    later = datetime.now(timezone.utc) + timedelta(seconds=5)
    answers = [
        problem(503, "Service Unavailable", "not ready", **{"retry-after": format_datetime(later)})
        for _ in range(3)
    ]
    retry = RetryPolicy(max_retries=2, max_wait=7.5)
    transport = httpx.MockTransport(scripted(answers, seen))
    with Client("http://hp.test", retry=retry, transport=transport) as hp:
        with pytest.raises(ServiceUnavailable) as unavailable:
            hp.ready()
    # An HTTP date a few seconds ahead (a second's resolution), twice, then the error.
    assert len(seen) == 3 and len(sleeps) == 2 and all(3.0 < s <= 5.0 for s in sleeps)
    assert unavailable.value.status == 503 and unavailable.value.detail == "not ready"


def test_a_retry_after_beyond_the_cap_is_raised_at_once(sleeps: list[float]) -> None:
    seen: list[httpx.Request] = []
    later = datetime.now(timezone.utc) + timedelta(hours=1)
    answers = [problem(503, "Service Unavailable", "down", **{"retry-after": format_datetime(later)})]
    transport = httpx.MockTransport(scripted(answers, seen))
    with Client("http://hp.test", retry=RetryPolicy(max_wait=7.5), transport=transport) as hp:
        with pytest.raises(ServiceUnavailable) as unavailable:
            hp.ready()
    assert len(seen) == 1 and sleeps == []
    assert unavailable.value.retry_after is not None and unavailable.value.retry_after > 3500


def test_a_lost_answer_is_retried_only_where_repeating_is_safe(sleeps: list[float]) -> None:
    def failing(error: httpx.TransportError, then: httpx.Response, seen: list[httpx.Request]) -> Handler:
        def handle(request: httpx.Request) -> httpx.Response:
            seen.append(request)
            if len(seen) == 1:
                raise error
            return then

        return handle

    # A keyed creating call whose answer was lost: sent again with the same key.
    seen: list[httpx.Request] = []
    lost = httpx.ReadTimeout("no answer")
    transport = httpx.MockTransport(failing(lost, httpx.Response(201, json=MESH), seen))
    with Client("http://hp.test", transport=transport) as hp:
        assert hp.upload_mesh(MESH_OBJ).id == MESH["id"]
    assert len(seen) == 2 and sleeps == [0.5]
    assert seen[0].headers["idempotency-key"] == seen[1].headers["idempotency-key"]
    # A delete whose answer was lost is not repeated (the second would say 404)...
    seen = []
    transport = httpx.MockTransport(failing(lost, httpx.Response(204), seen))
    with Client("http://hp.test", transport=transport) as hp:
        with pytest.raises(httpx.ReadTimeout):
            hp.delete_mesh("ab" * 32)
    assert len(seen) == 1
    # ...but one that never reached the server is.
    seen = []
    refused = httpx.ConnectError("connection refused")
    transport = httpx.MockTransport(failing(refused, httpx.Response(204), seen))
    with Client("http://hp.test", transport=transport) as hp:
        hp.delete_mesh("ab" * 32)
    assert len(seen) == 2


def test_other_errors_are_not_retried(sleeps: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [problem(400, "Bad Request", "azimuth_deg 1e308: must be a finite angle")]
    with Client("http://hp.test", transport=httpx.MockTransport(scripted(answers, seen))) as hp:
        with pytest.raises(BadRequest) as bad:
            hp.mesh("x")
    assert len(seen) == 1 and sleeps == []
    assert (bad.value.status, bad.value.title) == (400, "Bad Request")
    assert bad.value.method == "GET" and bad.value.url == "http://hp.test/v1/meshes/x"


def test_an_answer_that_is_no_problem_document_still_raises_by_status() -> None:
    answers = [httpx.Response(502, text="<html>bad gateway</html>")]
    with Client("http://hp.test", transport=httpx.MockTransport(scripted(answers, []))) as hp:
        with pytest.raises(ServerError) as error:
            hp.health()
    assert error.value.status == 502 and error.value.title == "Bad Gateway"
    assert "bad gateway" in error.value.detail
    # A proxy's JSON of another shape: the HTTP status still decides.
    answers = [httpx.Response(502, json={"status": "error", "title": None, "detail": 7})]
    with Client("http://hp.test", transport=httpx.MockTransport(scripted(answers, []))) as hp:
        with pytest.raises(ServerError) as error:
            hp.health()
    assert (error.value.status, error.value.title, error.value.detail) == (502, "Bad Gateway", "")


def test_the_token_goes_as_a_bearer() -> None:
    seen: list[httpx.Request] = []
    answers = [httpx.Response(200, json={"items": [], "next_cursor": None})]
    transport = httpx.MockTransport(scripted(answers, seen))
    with Client("http://hp.test", token="s3cret", transport=transport) as hp:
        assert hp.models().items == ()
    assert seen[0].headers["authorization"] == "Bearer s3cret"


def events(*blocks: str) -> bytes:
    return "".join(blocks).encode()


def progress(fraction: float, n: int) -> str:
    data = {"status": "running", "stage": "initial", "progress": fraction, "iteration": n,
            "iterations": 10, "loss": 0.5, "loss_terms": None}  # fmt: skip
    return f"event: progress\nid: {n}\ndata: {json.dumps(data)}\n\n"


def end(status: str = "succeeded") -> str:
    return f"event: end\ndata: {json.dumps(job(status, model_id=None))}\n\n"


def streaming(bodies: Iterator[bytes]) -> Handler:
    def handle(request: httpx.Request) -> httpx.Response:
        if request.url.path.endswith("/events"):
            return httpx.Response(
                200, content=next(bodies), headers={"content-type": "text/event-stream"}
            )
        return httpx.Response(200, json=job())

    return handle


def test_a_stream_that_times_out_is_reopened_until_the_end() -> None:
    bodies = iter(
        [
            events(": keep-alive\n\n", progress(0.1, 1), progress(0.5, 2), "event: timeout\ndata: {}\n\n"),
            events(progress(0.5, 1), progress(1.0, 2), end()),
        ]
    )
    with Client("http://hp.test", transport=httpx.MockTransport(streaming(bodies))) as hp:
        handle = hp.training_job(TrainingJob.from_json(job()))
        seen = [(e.event, e.progress.progress) for e in handle.events()]
    assert seen == [("progress", 0.1), ("progress", 0.5), ("progress", 0.5), ("progress", 1.0), ("end", 1.0)]
    assert handle.status == "succeeded"


def test_reopening_is_bounded_and_a_deleted_job_raises() -> None:
    closing = iter([events(progress(0.1, 1))] * 3)
    transport = httpx.MockTransport(streaming(closing))
    with Client("http://hp.test", max_reconnects=2, transport=transport) as hp:
        handle = hp.training_job(TrainingJob.from_json(job()))
        with pytest.raises(EventStreamError):
            list(handle.events())
    gone = {"type": "about:blank", "title": "Not Found", "status": 404, "detail": "gone"}
    deleted = iter([events(progress(1.0, 1), f"event: error\ndata: {json.dumps(gone)}\n\n")])
    with Client("http://hp.test", transport=httpx.MockTransport(streaming(deleted))) as hp:
        handle = hp.training_job(TrainingJob.from_json(job()))
        with pytest.raises(NotFound):
            list(handle.events())


def test_streams_that_end_at_their_bound_do_not_count_as_failures() -> None:
    bound = "event: timeout\ndata: {}\n\n"
    bodies = iter([events(progress(0.1, n), bound) for n in range(5)] + [events(end())])
    transport = httpx.MockTransport(streaming(bodies))
    with Client("http://hp.test", max_reconnects=1, transport=transport) as hp:
        handle = hp.training_job(TrainingJob.from_json(job()))
        seen = [e.event for e in handle.events()]
    assert seen == ["progress"] * 5 + ["end"]


def test_the_sse_parser_follows_the_format() -> None:
    parser = SseParser()
    lines = ["retry: 10", ": comment", "event: progress", "id: 7", "data: {", "data:}", ""]
    parsed = [parser.line(line) for line in lines]
    assert parsed[:-1] == [None] * 6
    last = parsed[-1]
    assert last is not None and (last.event, last.id, last.data) == ("progress", "7", "{\n}")
    assert parser.line("") is None  # a blank line alone dispatches nothing
    follower = EventFollower(max_reconnects=0)
    assert follower.feed("event: something-new") is None
    assert follower.feed("data: {}") is None and follower.feed("") is None


def test_waiting_polls_within_the_read_timeout_and_a_servers_limit() -> None:
    seen: list[httpx.Request] = []
    too_long = "wait 9: at most 4 seconds (the server's request timeout less one)"
    answers = [
        problem(400, "Bad Request", too_long),
        httpx.Response(200, json=job("running")),
        httpx.Response(200, json=job("succeeded")),
    ]
    transport = httpx.MockTransport(scripted(answers, seen))
    with Client("http://hp.test", timeout=10.0, transport=transport) as hp:
        handle = hp.training_job(TrainingJob.from_json(job()))
        assert handle.wait().status == "succeeded"
    # 9 s within the 10 s read timeout; the server's 400 halves it, and it stays halved.
    assert [r.url.params["wait"] for r in seen] == ["9", "4", "4"]
    # Another 400 is the caller's to see.
    answers = [problem(400, "Bad Request", "the job id is malformed")]
    transport = httpx.MockTransport(scripted(answers, []))
    with Client("http://hp.test", transport=transport) as hp:
        with pytest.raises(BadRequest):
            hp.training_job(TrainingJob.from_json(job())).wait()


def test_waiting_long_polls_and_times_out(sleeps: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [httpx.Response(200, json=job("running")) for _ in range(3)]
    with Client("http://hp.test", transport=httpx.MockTransport(scripted(answers, seen))) as hp:
        handle = hp.training_job(TrainingJob.from_json(job()))
        with pytest.raises(WaitTimeout):
            handle.wait(timeout=0.0)
        assert seen == []
        handle.refresh(wait=3)
    assert seen[0].url.params["wait"] == "3"


def test_the_async_client_retries_alike(sleeps: list[float]) -> None:
    import anyio

    seen: list[httpx.Request] = []
    answers = [
        problem(429, "Too Many Requests", "full", **{"retry-after": "1.5"}),
        httpx.Response(202, json=job()),
    ]

    async def main() -> str:
        transport = httpx.MockTransport(scripted(answers, seen))
        async with AsyncClient("http://hp.test", transport=transport) as hp:
            handle = await hp.train(MESH_OBJ, b"<svg/>", {"image": {}}, config={"seed": 1})
            return handle.id

    assert anyio.run(main) == job()["id"]
    assert sleeps == [1.5]
    assert seen[0].headers["idempotency-key"] == seen[1].headers["idempotency-key"]
    form = seen[1].read()
    assert b'name="config"' in form and b'{"seed": 1}' in form and b'filename="sketch.svg"' in form


def test_too_many_requests_carries_retry_after() -> None:
    answers = [problem(429, "Too Many Requests", "full", **{"retry-after": "30"})]
    retry = RetryPolicy(max_retries=0)
    transport = httpx.MockTransport(scripted(answers, []))
    with Client("http://hp.test", retry=retry, transport=transport) as hp:
        with pytest.raises(TooManyRequests) as full:
            hp.upload_mesh(MESH_OBJ)
    assert full.value.retry_after == 30.0


MESH_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def test_inputs_become_the_bytes_the_service_reads() -> None:
    class Arrays:
        vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 0.0]])
        faces = np.array([[0, 1, 2]])

    assert obj_text(Arrays.vertices, Arrays.faces) == (
        b"v 0.0 0.0 0.0\nv 1.0 0.0 0.0\nv 0.0 1.5 0.0\nf 1 2 3\n"
    )
    assert mesh_part(Arrays())[0] == "mesh.obj"
    assert mesh_part(io.BytesIO(MESH_OBJ))[1] == MESH_OBJ
    picture = Image.new("L", (8, 8), 255)
    name, data, kind = sketch_part(picture)
    assert (name, kind) == ("sketch.png", "image/png") and data.startswith(b"\x89PNG")
    assert sketch_part(data)[0] == "sketch.png"
    assert sketch_part({"strokes": []})[1] == b'{"strokes": []}'
    assert sketch_part(b"<svg/>")[0] == "sketch.svg"
    with pytest.raises(ValueError, match="as bytes"):
        sketch_part("<svg/>")


def test_a_stored_mesh_is_not_uploaded_again() -> None:
    stored = Mesh.from_json(MESH)
    with pytest.raises(TypeError, match="stored already"):
        mesh_part(stored)
