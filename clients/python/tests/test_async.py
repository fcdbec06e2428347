"""The async client against the real server: the same calls as the sync one's, awaited."""

from __future__ import annotations

import json
import uuid

import pytest
from conftest import EXAMPLES, QUICK, TOKEN, Server, Trained

from human_perspective import (
    AsyncClient,
    BadRequest,
    Drawing,
    NotFound,
    Png,
    TrainingEvent,
    Unauthorized,
)

CAMERA = json.loads((EXAMPLES / "camera.json").read_text())
pytestmark = pytest.mark.asyncio


async def test_train_follow_and_render(server: Server) -> None:
    async with AsyncClient(server.url) as hp:
        assert await hp.health() == {"status": "ok"}
        mesh = await hp.upload_mesh(EXAMPLES / "scene.obj")
        job = await hp.train(mesh, EXAMPLES / "sketch.svg", CAMERA, config=QUICK, name="async")
        events: list[TrainingEvent] = [event async for event in job.events()]
        assert events[-1].event == "end" and events[-1].job is not None
        assert job.status == "succeeded" and (await job.wait(timeout=5)).status == "succeeded"
        model = await job.model()
        assert model.info.name == "async" and model.info.mesh_id == mesh.id
        svg = await model.render(azimuth_deg=90)
        drawing = await model.render("json", azimuth_deg=90)
        png = await model.render("png", azimuth_deg=90, scale=0.25)
        assert svg.startswith("<svg") and isinstance(drawing, Drawing) and isinstance(png, Png)
        assert drawing.curves[0].points.shape[1] == 2
        assert png.image().size == (CAMERA["image"]["width"] // 4, CAMERA["image"]["height"] // 4)
        turntable = await model.turntable(
            azimuth_from_deg=0, azimuth_to_deg=90, azimuth_step_deg=90
        )
        assert [v.svg for v in turntable.views][1] == svg
        assert (await hp.contours(mesh, CAMERA)).startswith("<svg")
        assert [a.outcome for a in await job.attempts()] == ["succeeded"]


async def test_errors_cancel_and_idempotency(server: Server, trained: Trained) -> None:
    async with AsyncClient(server.url) as hp:
        model = await hp.model(trained.model.id)
        with pytest.raises(BadRequest) as bad:
            await model.render(elevation_deg=400)
        assert bad.value.status == 400 and "elevation_deg" in bad.value.detail
        with pytest.raises(NotFound):
            await hp.training_job(str(uuid.uuid4()))
        key, sketch = str(uuid.uuid4()), EXAMPLES / "sketch.svg"
        first = await hp.train(trained.mesh, sketch, CAMERA, config=QUICK, idempotency_key=key)
        again = await hp.train(trained.mesh, sketch, CAMERA, config=QUICK, idempotency_key=key)
        assert again.id == first.id
        await first.cancel()
        assert (await first.wait(timeout=60)).status == "cancelled"
        page = await hp.training_jobs(status="cancelled", limit=100)
        assert first.id in [j.id for j in page.items]


async def test_tokens(token_server: Server) -> None:
    async with AsyncClient(token_server.url, token="wrong") as wrong:
        with pytest.raises(Unauthorized):
            await wrong.models()
    async with AsyncClient(token_server.url, token=TOKEN) as hp:
        assert (await hp.models()).items == ()
