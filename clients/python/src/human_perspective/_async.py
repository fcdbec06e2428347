"""The asynchronous client: `AsyncClient` and its handles, twins of the sync ones. Both
send the same calls (`_ops`) through the same policy (`_core`); only the sending and the
waiting are async here (`httpx.AsyncClient`, `anyio`: asyncio or trio)."""

from __future__ import annotations

from collections.abc import AsyncIterator, Sequence
from types import TracebackType
from typing import Any, Literal, TypeVar, overload

import anyio
import httpx
from typing_extensions import Unpack

from . import _ops as ops
from ._core import Call, EventFollower, RetryPolicy, Waiter, max_poll_secs, raise_for_status
from ._inputs import CameraInput, FileInput, MeshInput, SketchInput
from ._sync import DEFAULT_URL, http_options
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
# Replaced by the tests of the retries, which check the waits without waiting.
_sleep = anyio.sleep


class AsyncClient:
    """`Client`, async: the same methods, awaited (`events()` is an async iterator).
    Use it as `async with AsyncClient(...) as hp:`, or `await hp.aclose()`."""

    def __init__(
        self,
        base_url: str = DEFAULT_URL,
        *,
        token: str | None = None,
        timeout: float | httpx.Timeout = 60.0,
        retry: RetryPolicy | None = None,
        max_reconnects: int = 10,
        transport: httpx.AsyncBaseTransport | None = None,
    ) -> None:
        self.retry = retry or RetryPolicy()
        self.max_reconnects = max_reconnects
        self.max_poll_secs = max_poll_secs(timeout)
        options = http_options(base_url, token, timeout)
        self._http = httpx.AsyncClient(transport=transport, **options)

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def _send(self, call: Call[Any], *, stream: bool = False) -> httpx.Response:
        attempt = 0
        while True:
            try:
                response = await self._http.send(call.request(self._http), stream=stream)
            except httpx.TransportError as error:
                delay = self.retry.delay_after_error(error, call, attempt)
                if delay is None:
                    raise
            else:
                delay = self.retry.delay(response, attempt)
                if delay is None:
                    break
                await response.aclose()
            await _sleep(delay)
            attempt += 1
        if response.status_code >= 400:
            await response.aread()
            await response.aclose()
            raise_for_status(response)
        return response

    async def _run(self, call: Call[T]) -> T:
        return call.decode(await self._send(call))

    async def health(self) -> dict[str, Any]:
        return await self._run(ops.healthz())

    async def ready(self) -> dict[str, Any]:
        return await self._run(ops.readyz())

    async def upload_mesh(
        self, mesh: MeshInput, *, up: str | None = None, idempotency_key: str | None = None
    ) -> Mesh:
        return await self._run(ops.create_mesh(mesh, up, idempotency_key))

    async def mesh(self, id: str) -> Mesh:
        return await self._run(ops.get_mesh(id))

    async def meshes(
        self,
        *,
        limit: int | None = None,
        cursor: str | None = None,
        order: ops.Order | None = None,
    ) -> Page[Mesh]:
        return await self._run(ops.list_meshes(limit, cursor, order))

    async def delete_mesh(self, mesh: Mesh | str) -> None:
        await self._run(ops.delete_mesh(mesh.id if isinstance(mesh, Mesh) else mesh))

    async def train(
        self,
        mesh: MeshInput | Mesh,
        sketch: SketchInput | Sequence[SketchInput],
        camera: CameraInput | Sequence[CameraInput] | None = None,
        **options: Unpack[TrainOptions],
    ) -> AsyncTrainingJobHandle:
        call = ops.create_training_job(mesh, sketch, camera, **options)
        return AsyncTrainingJobHandle(self, await self._run(call))

    async def training_job(self, job: str | TrainingJob) -> AsyncTrainingJobHandle:
        info = job if isinstance(job, TrainingJob) else await self._run(ops.get_training_job(job))
        return AsyncTrainingJobHandle(self, info)

    async def training_jobs(
        self,
        *,
        limit: int | None = None,
        cursor: str | None = None,
        order: ops.Order | None = None,
        status: JobStatus | None = None,
    ) -> Page[TrainingJob]:
        return await self._run(ops.list_training_jobs(limit, cursor, order, status))

    async def model(self, model: str | Model) -> AsyncModelHandle:
        info = model if isinstance(model, Model) else await self._run(ops.get_model(model))
        return AsyncModelHandle(self, info)

    async def models(
        self,
        *,
        limit: int | None = None,
        cursor: str | None = None,
        order: ops.Order | None = None,
    ) -> Page[Model]:
        return await self._run(ops.list_models(limit, cursor, order))

    async def import_model(
        self, file: FileInput, *, idempotency_key: str | None = None
    ) -> AsyncModelHandle:
        return AsyncModelHandle(self, await self._run(ops.import_model(file, idempotency_key)))

    async def fit_camera(
        self, mesh: MeshInput | Mesh, sketch: SketchInput, **options: Unpack[CameraFitOptions]
    ) -> CameraFit:
        return await self._run(ops.fit_camera(mesh, sketch, **options))

    @overload
    async def contours(
        self, mesh: Mesh | str, camera: CameraInput, *, format: Literal["svg"] = "svg"
    ) -> str: ...
    @overload
    async def contours(
        self, mesh: Mesh | str, camera: CameraInput, *, format: Literal["json"]
    ) -> Drawing: ...
    async def contours(
        self, mesh: Mesh | str, camera: CameraInput, *, format: ops.ContoursFormat = "svg"
    ) -> str | Drawing:
        return await self._run(ops.contours(mesh, camera, format))


class AsyncTrainingJobHandle:
    """`TrainingJobHandle`, async."""

    def __init__(self, client: AsyncClient, info: TrainingJob) -> None:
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

    async def refresh(self, *, wait: int | None = None) -> TrainingJob:
        self.info = await self._client._run(ops.get_training_job(self.id, wait))
        return self.info

    async def wait(self, timeout: float | None = None) -> TrainingJob:
        waiter = Waiter(timeout, self._client.max_poll_secs)
        while not self.info.ended:
            wait = waiter.next_wait(self.info)
            try:
                await self.refresh(wait=wait)
            except BadRequest as error:
                if not waiter.shorter(error, wait):
                    raise
        return self.info

    async def events(self) -> AsyncIterator[TrainingEvent]:
        """`TrainingJobHandle.events`, async. Leaving the loop early leaves its stream open
        until the generator is collected: close it at once with
        `async with contextlib.aclosing(job.events()) as events: async for event in events:`."""
        follower = EventFollower(self._client.max_reconnects)
        while True:
            response = await self._client._send(ops.training_job_events(self.id), stream=True)
            failure: httpx.TransportError | None = None
            try:
                async for line in response.aiter_lines():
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
                await response.aclose()
            follower.reconnect(failure)

    async def cancel(self) -> TrainingJob:
        self.info = await self._client._run(ops.cancel_training_job(self.id))
        return self.info

    async def delete(self) -> None:
        await self._client._run(ops.delete_training_job(self.id))

    async def attempts(self) -> tuple[TrainingJobAttempt, ...]:
        return await self._client._run(ops.training_job_attempts(self.id))

    async def model(self, timeout: float | None = None) -> AsyncModelHandle:
        job = await self.wait(timeout)
        if job.model_id is None:
            raise TrainingFailed(job)
        return await self._client.model(job.model_id)


class AsyncModelHandle:
    """`ModelHandle`, async."""

    def __init__(self, client: AsyncClient, info: Model) -> None:
        self._client = client
        self.info = info

    def __repr__(self) -> str:
        return f"<model {self.id}>"

    @property
    def id(self) -> str:
        return self.info.id

    async def refresh(self) -> Model:
        self.info = await self._client._run(ops.get_model(self.id))
        return self.info

    @overload
    async def render(
        self, format: Literal["svg"] = "svg", **options: Unpack[RenderOptions]
    ) -> str: ...
    @overload
    async def render(
        self, format: Literal["json"], **options: Unpack[RenderOptions]
    ) -> Drawing: ...
    @overload
    async def render(self, format: Literal["png"], **options: Unpack[RenderOptions]) -> Png: ...
    async def render(
        self, format: ops.RenderFormat = "svg", **options: Unpack[RenderOptions]
    ) -> str | Drawing | Png:
        return await self._client._run(ops.render(self.id, format, **options))

    @overload
    async def turntable(
        self, format: Literal["json"] = "json", **options: Unpack[TurntableOptions]
    ) -> Turntable: ...
    @overload
    async def turntable(
        self, format: Literal["png"], **options: Unpack[TurntableOptions]
    ) -> Png: ...
    async def turntable(
        self, format: ops.TurntableFormat = "json", **options: Unpack[TurntableOptions]
    ) -> Turntable | Png:
        return await self._client._run(ops.turntable(self.id, format, **options))

    async def file(self) -> bytes:
        return await self._client._run(ops.download_model(self.id))

    async def rename(self, name: str | None) -> Model:
        self.info = await self._client._run(ops.update_model(self.id, name))
        return self.info

    async def delete(self) -> None:
        await self._client._run(ops.delete_model(self.id))
