"""The synchronous client: `Client`, and the handles of a training job and a model."""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from types import TracebackType
from typing import Any, Literal, TypeVar, overload

import httpx
from typing_extensions import Unpack

from . import _ops as ops
from ._core import Call, EventFollower, RetryPolicy, Waiter, max_poll_secs, raise_for_status
from ._inputs import CameraInput, FileInput, MeshInput, SketchInput
from .errors import BadRequest, TrainingFailed
from .options import CameraFitOptions, RenderOptions, TrainOptions, TurntableOptions
from .resources import (
    CameraFit,
    Drawing,
    JobStatus,
    Mesh,
    Model,
    Page,
    Png,
    TrainingEvent,
    TrainingJob,
    TrainingJobAttempt,
    Turntable,
)

T = TypeVar("T")
DEFAULT_URL = "http://127.0.0.1:8080"
USER_AGENT = "human-perspective-client/0.1.0"
# Replaced by the tests of the retries, which check the waits without waiting.
_sleep = time.sleep


def http_options(
    base_url: str, token: str | None, timeout: float | httpx.Timeout
) -> dict[str, Any]:
    """What both clients' `httpx` clients are made with."""
    headers = {"User-Agent": USER_AGENT}
    if token is not None:
        headers["Authorization"] = f"Bearer {token}"
    return {"base_url": base_url, "headers": headers, "timeout": timeout}


class Client:
    """A client of the human-perspective service.

    `token` is the server's API token (`HP_API_TOKEN`), sent as `Authorization: Bearer`.
    `timeout` bounds each request (seconds; the event stream's reads too; `wait()` polls
    within it). Answers `429` and `503` are retried as `retry` says (default: 3 times,
    waiting their `Retry-After`; one beyond 30 s is raised at once), and so are requests
    that got no answer when sending them again is safe. Use it as a context manager, or call
    `close()`.
    """

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        *,
        token: str | None = None,
        timeout: float | httpx.Timeout = 60.0,
        retry: RetryPolicy | None = None,
        max_reconnects: int = 10,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        self.retry = retry or RetryPolicy()
        self.max_reconnects = max_reconnects
        self.max_poll_secs = max_poll_secs(timeout)
        self._http = httpx.Client(transport=transport, **http_options(base_url, token, timeout))

    def __enter__(self) -> Client:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    # The one place requests go out: the bounded retries, then the typed errors.
    def _send(self, call: Call[Any], *, stream: bool = False) -> httpx.Response:
        attempt = 0
        while True:
            try:
                response = self._http.send(call.request(self._http), stream=stream)
            except httpx.TransportError as error:
                delay = self.retry.delay_after_error(error, call, attempt)
                if delay is None:
                    raise
            else:
                delay = self.retry.delay(response, attempt)
                if delay is None:
                    break
                response.close()
            _sleep(delay)
            attempt += 1
        if response.status_code >= 400:
            response.read()
            response.close()
            raise_for_status(response)
        return response

    def _run(self, call: Call[T]) -> T:
        return call.decode(self._send(call))

    # --- Probes ---------------------------------------------------------------------------

    def health(self) -> dict[str, Any]:
        """`/healthz`: `{"status": "ok"}` while the process answers."""
        return self._run(ops.healthz())

    def ready(self) -> dict[str, Any]:
        """`/readyz`: `{"status": "ready"}`, or `ServiceUnavailable`."""
        return self._run(ops.readyz())

    # --- Meshes ---------------------------------------------------------------------------

    def upload_mesh(
        self, mesh: MeshInput, *, up: str | None = None, idempotency_key: str | None = None
    ) -> Mesh:
        """Stores an OBJ (a path, bytes, an open file or a trimesh-like object with
        `vertices` and `faces`); the same bytes again give the same mesh. `up`: which way is
        up in the file (`+y` default, `+z`, … or `x,y,z`)."""
        return self._run(ops.create_mesh(mesh, up, idempotency_key))

    def mesh(self, id: str) -> Mesh:
        return self._run(ops.get_mesh(id))

    def meshes(
        self,
        *,
        limit: int | None = None,
        cursor: str | None = None,
        order: ops.Order | None = None,
    ) -> Page[Mesh]:
        return self._run(ops.list_meshes(limit, cursor, order))

    def delete_mesh(self, mesh: Mesh | str) -> None:
        self._run(ops.delete_mesh(mesh.id if isinstance(mesh, Mesh) else mesh))

    # --- Training -------------------------------------------------------------------------

    def train(
        self,
        mesh: MeshInput | Mesh,
        sketch: SketchInput | Sequence[SketchInput],
        camera: CameraInput | Sequence[CameraInput] | None = None,
        **options: Unpack[TrainOptions],
    ) -> TrainingJobHandle:
        """Queues a training job and returns its handle.

        `mesh`: an OBJ (as `upload_mesh` takes it) or a stored `Mesh`. `sketch`: SVG, stroke
        JSON (a dict too), DifferSketching JSON, PNG or JPEG, or a PIL image; a list of up to
        4 sketches of the mesh from other views. `camera`: camera JSON (a dict, path or
        bytes), one per sketch, or None / `"auto"` to fit it to the sketch first.
        """
        call = ops.create_training_job(mesh, sketch, camera, **options)
        return TrainingJobHandle(self, self._run(call))

    def training_job(self, job: str | TrainingJob) -> TrainingJobHandle:
        """The handle of a job (read now when given by id)."""
        info = job if isinstance(job, TrainingJob) else self._run(ops.get_training_job(job))
        return TrainingJobHandle(self, info)

    def training_jobs(
        self,
        *,
        limit: int | None = None,
        cursor: str | None = None,
        order: ops.Order | None = None,
        status: JobStatus | None = None,
    ) -> Page[TrainingJob]:
        return self._run(ops.list_training_jobs(limit, cursor, order, status))

    # --- Models ---------------------------------------------------------------------------

    def model(self, model: str | Model) -> ModelHandle:
        """The handle of a model (read now when given by id)."""
        info = model if isinstance(model, Model) else self._run(ops.get_model(model))
        return ModelHandle(self, info)

    def models(
        self,
        *,
        limit: int | None = None,
        cursor: str | None = None,
        order: ops.Order | None = None,
    ) -> Page[Model]:
        """Models without their `config` (the model's own read has it)."""
        return self._run(ops.list_models(limit, cursor, order))

    def import_model(self, file: FileInput, *, idempotency_key: str | None = None) -> ModelHandle:
        """Stores a model file (`.hpm`, as `ModelHandle.file()` gives it) under a new id."""
        return ModelHandle(self, self._run(ops.import_model(file, idempotency_key)))

    # --- Cameras and drawings -------------------------------------------------------------

    def fit_camera(
        self, mesh: MeshInput | Mesh, sketch: SketchInput, **options: Unpack[CameraFitOptions]
    ) -> CameraFit:
        """The camera that aligns the mesh with the sketch (synchronous: seconds)."""
        return self._run(ops.fit_camera(mesh, sketch, **options))

    @overload
    def contours(
        self, mesh: Mesh | str, camera: CameraInput, *, format: Literal["svg"] = "svg"
    ) -> str: ...
    @overload
    def contours(
        self, mesh: Mesh | str, camera: CameraInput, *, format: Literal["json"]
    ) -> Drawing: ...
    def contours(
        self, mesh: Mesh | str, camera: CameraInput, *, format: ops.ContoursFormat = "svg"
    ) -> str | Drawing:
        """The analytic line drawing of a stored mesh in a camera (no model): SVG text, or
        its curves (`format="json"`)."""
        return self._run(ops.contours(mesh, camera, format))


class TrainingJobHandle:
    """A training job's handle: `info` is the job as last read."""

    def __init__(self, client: Client, info: TrainingJob) -> None:
        self._client = client
        self.info = info

    def __repr__(self) -> str:
        return f"<training job {self.id} {self.info.status}>"

    @property
    def id(self) -> str:
        return self.info.id

    @property
    def status(self) -> JobStatus:
        return self.info.status

    def refresh(self, *, wait: int | None = None) -> TrainingJob:
        """Reads the job again; `wait` (0–25 s) long-polls until it has ended."""
        self.info = self._client._run(ops.get_training_job(self.id, wait))
        return self.info

    def wait(self, timeout: float | None = None) -> TrainingJob:
        """Waits until the job has ended (whatever its status) and returns it; raises
        `WaitTimeout` after `timeout` seconds (None: until it ends)."""
        waiter = Waiter(timeout, self._client.max_poll_secs)
        while not self.info.ended:
            wait = waiter.next_wait(self.info)
            try:
                self.refresh(wait=wait)
            except BadRequest as error:
                if not waiter.shorter(error, wait):
                    raise
        return self.info

    def events(self) -> Iterator[TrainingEvent]:
        """The job's live events until it ends: `progress` whenever it changed, then `end`
        (with the whole job, also in `info`). A stream the server closes early (its time
        bound) is reopened, at most the client's `max_reconnects` times."""
        follower = EventFollower(self._client.max_reconnects)
        while True:
            response = self._client._send(ops.training_job_events(self.id), stream=True)
            failure: httpx.TransportError | None = None
            try:
                for line in response.iter_lines():
                    event = follower.feed(line)
                    if event is None:
                        continue
                    if event.job is not None:
                        self.info = event.job
                    yield event
                    if follower.ended:
                        return
            except httpx.TransportError as error:
                failure = error
            finally:
                response.close()
            follower.reconnect(failure)

    def cancel(self) -> TrainingJob:
        """Cancels the job (a queued one at once, a running one within seconds: `wait()`);
        an ended one stays as it is."""
        self.info = self._client._run(ops.cancel_training_job(self.id))
        return self.info

    def delete(self) -> None:
        """Deletes the ended job (its model stays); `Conflict` while it is queued or runs."""
        self._client._run(ops.delete_training_job(self.id))

    def attempts(self) -> tuple[TrainingJobAttempt, ...]:
        return self._client._run(ops.training_job_attempts(self.id))

    def model(self, timeout: float | None = None) -> ModelHandle:
        """The trained model, once the job has ended (waiting as `wait` does); raises
        `TrainingFailed` when it failed or was cancelled."""
        job = self.wait(timeout)
        if job.model_id is None:
            raise TrainingFailed(job)
        return self._client.model(job.model_id)


class ModelHandle:
    """A model's handle: `info` is the model as last read."""

    def __init__(self, client: Client, info: Model) -> None:
        self._client = client
        self.info = info

    def __repr__(self) -> str:
        return f"<model {self.id}>"

    @property
    def id(self) -> str:
        return self.info.id

    def refresh(self) -> Model:
        self.info = self._client._run(ops.get_model(self.id))
        return self.info

    @overload
    def render(self, format: Literal["svg"] = "svg", **options: Unpack[RenderOptions]) -> str: ...
    @overload
    def render(self, format: Literal["json"], **options: Unpack[RenderOptions]) -> Drawing: ...
    @overload
    def render(self, format: Literal["png"], **options: Unpack[RenderOptions]) -> Png: ...
    def render(
        self, format: ops.RenderFormat = "svg", **options: Unpack[RenderOptions]
    ) -> str | Drawing | Png:
        """A view in the model's hand: SVG text, its curves as numpy arrays (`"json"`), or a
        PNG (`Png`: bytes, `.image()` for PIL). `azimuth_deg`/`elevation_deg` turn the
        object; `camera` draws in another camera; `mesh` draws another stored mesh."""
        return self._client._run(ops.render(self.id, format, **options))

    @overload
    def turntable(
        self, format: Literal["json"] = "json", **options: Unpack[TurntableOptions]
    ) -> Turntable: ...
    @overload
    def turntable(self, format: Literal["png"], **options: Unpack[TurntableOptions]) -> Png: ...
    def turntable(
        self, format: ops.TurntableFormat = "json", **options: Unpack[TurntableOptions]
    ) -> Turntable | Png:
        """Views from `azimuth_from_deg` to `azimuth_to_deg` every `azimuth_step_deg`: their
        SVGs, or an animated PNG (`"png"`)."""
        return self._client._run(ops.turntable(self.id, format, **options))

    def file(self) -> bytes:
        """The model file (`.hpm`), for `import_model` or the CLI."""
        return self._client._run(ops.download_model(self.id))

    def rename(self, name: str | None) -> Model:
        """Labels the model (None removes the label)."""
        self.info = self._client._run(ops.update_model(self.id, name))
        return self.info

    def delete(self) -> None:
        self._client._run(ops.delete_model(self.id))
