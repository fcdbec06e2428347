"""The sync client against the real server: every input kind, training with its events,
cancellation, renders, camera fits, contours, model files, and the typed errors."""

from __future__ import annotations

import io
import json
import uuid

import httpx
import numpy as np
import pytest
import human_perspective._sync as sync_module
from conftest import EXAMPLES, LONG, QUICK, TOKEN, Server, Trained

from human_perspective import (
    ApiError,
    BadRequest,
    Client,
    Conflict,
    Drawing,
    NotFound,
    Png,
    RetryPolicy,
    SketchInput,
    TooManyRequests,
    TrainingFailed,
    Unauthorized,
    UnprocessableEntity,
)

CAMERA = json.loads((EXAMPLES / "camera.json").read_text())


class Tetrahedron:
    """A trimesh-like object: arrays of vertices and 0-based triangles."""

    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def test_probes(client: Client) -> None:
    assert client.health() == {"status": "ok"}
    assert client.ready() == {"status": "ready"}


def test_meshes_upload_from_a_path_bytes_an_open_file_and_arrays(client: Client) -> None:
    scene = EXAMPLES / "scene.obj"
    by_path = client.upload_mesh(scene)
    assert by_path.file_name == "scene.obj" and by_path.faces == 4364 and by_path.up_axis == "+y"
    # Content-addressed: the same bytes, however given, are the same mesh.
    assert client.upload_mesh(scene.read_bytes()).id == by_path.id
    with open(scene, "rb") as file:
        assert client.upload_mesh(file).id == by_path.id
    tetrahedron = client.upload_mesh(Tetrahedron(), up="+z")
    assert (tetrahedron.vertices, tetrahedron.faces, tetrahedron.up_axis) == (4, 4, "+z")
    assert client.mesh(tetrahedron.id) == tetrahedron
    listed = client.meshes(order="desc", limit=100)
    assert tetrahedron.id in [m.id for m in listed.items]
    client.delete_mesh(tetrahedron)
    with pytest.raises(NotFound):
        client.mesh(tetrahedron.id)


def test_training_reports_progress_then_ends_with_a_model(trained: Trained) -> None:
    events = trained.events
    assert events[-1].event == "end" and all(e.event == "progress" for e in events[:-1])
    fractions = [e.progress.progress for e in events]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    end = events[-1].job
    assert end is not None and end.status == "succeeded" and end.model_id == trained.model.id
    assert trained.job.info == end and trained.job.wait(timeout=1) == end
    model = trained.model.info
    assert model.mesh_id == trained.mesh.id and model.job_id == trained.job.id
    assert model.training_camera["image"] == CAMERA["image"] and model.config is not None
    assert 0 < model.metrics["training_view"]["alignment_ratio"] < 1.5
    # An ended job's stream is its last progress and its end, at once.
    assert [e.event for e in trained.job.events()] == ["progress", "end"]
    (attempt,) = trained.job.attempts()
    assert attempt.outcome == "succeeded" and attempt.ended_at is not None


def test_sketches_as_svg_bytes_files_stroke_json_png_jpeg_and_pil_images(
    client: Client, trained: Trained
) -> None:
    png = trained.model.render("png")
    picture = png.image()
    jpeg = io.BytesIO()
    picture.convert("RGB").save(jpeg, "JPEG")
    drawing = trained.model.render("json")
    strokes = {
        "image": {"width": drawing.image.width, "height": drawing.image.height},
        "strokes": [{"points": curve.points.tolist()} for curve in drawing.curves],
    }
    svg = (EXAMPLES / "sketch.svg").read_bytes()
    sketches: dict[str, SketchInput] = {
        "svg bytes": svg,
        "open file": io.BytesIO(svg),
        "stroke JSON": strokes,
        "PNG": png,
        "JPEG": jpeg.getvalue(),
        "PIL image": picture,
    }
    jobs = {}
    for kind, sketch in sketches.items():
        job = client.train(trained.mesh, sketch, CAMERA, config=QUICK, name=kind)
        assert job.status == "queued" and job.info.name == kind, kind
        jobs[kind] = job
    # Only their inputs were under test: stop them (a running one within seconds).
    for job in jobs.values():
        job.cancel()
    for kind, job in jobs.items():
        assert job.wait(timeout=60).status in ("cancelled", "succeeded"), kind


def test_cameras_as_a_dict_a_path_or_bytes_draw_the_same(
    client: Client, trained: Trained
) -> None:
    path = EXAMPLES / "camera.json"
    by_dict = client.contours(trained.mesh, CAMERA)
    assert by_dict.startswith("<svg")
    assert client.contours(trained.mesh.id, path) == by_dict
    assert client.contours(trained.mesh, path.read_bytes()) == by_dict
    curves = client.contours(trained.mesh, CAMERA, format="json")
    assert isinstance(curves, Drawing) and curves.image.width == CAMERA["image"]["width"]
    assert all(c.points.shape[1] == 2 and c.points3d.shape[1] == 3 for c in curves.curves)
    assert all(c.analytic_points is None for c in curves.curves)


def test_a_cancelled_job_has_no_model_and_can_then_be_deleted(client: Client) -> None:
    job = client.train(
        EXAMPLES / "scene.obj", EXAMPLES / "sketch.svg", EXAMPLES / "camera.json", config=LONG
    )
    with pytest.raises(Conflict) as refused:
        job.delete()  # queued or running: cancel first
    assert refused.value.status == 409 and "cancel it first" in refused.value.detail
    for event in job.events():
        if event.progress.status == "running":
            break
    assert job.cancel().status in ("running", "cancelled")
    assert job.wait(timeout=60).status == "cancelled"
    with pytest.raises(TrainingFailed) as failed:
        job.model()
    assert failed.value.job.status == "cancelled"
    assert job.attempts()[-1].outcome == "cancelled"
    job.delete()
    with pytest.raises(NotFound):
        client.training_job(job.id)


def test_renders_as_svg_curves_png_and_turntables(trained: Trained) -> None:
    model, camera = trained.model, CAMERA
    svg = model.render(azimuth_deg=45, layers=["analytic", "deviated"])
    assert svg.startswith("<svg") and svg != model.render(azimuth_deg=45)
    drawing = model.render("json", azimuth_deg=45, elevation_deg=10)
    assert drawing.curves and drawing.sample_spacing_px > 0
    for curve in drawing.curves:
        assert curve.kind in ("silhouette", "crease", "boundary")
        assert curve.points.dtype == np.float64 and curve.points.shape[1] == 2
        assert curve.analytic_points is not None
        assert curve.points.shape == curve.analytic_points.shape
        assert len(curve.points3d) == len(curve.points)
    png = model.render("png", azimuth_deg=45, scale=0.5)
    assert isinstance(png, Png) and png.startswith(b"\x89PNG")
    width, height = camera["image"]["width"], camera["image"]["height"]
    assert png.image().size == (width // 2, height // 2)
    # An explicit camera goes in the POST's body: the training camera draws the same view.
    assert model.render(camera=camera, azimuth_deg=45) == model.render(azimuth_deg=45)
    # Another stored mesh, drawn where the training mesh was.
    other = model.render(mesh=trained.mesh.id, turn_deg=(90, 10))
    assert other.startswith("<svg")
    turntable = model.turntable(azimuth_from_deg=0, azimuth_to_deg=90, azimuth_step_deg=45)
    assert [v.azimuth_deg for v in turntable.views] == [0, 45, 90]
    assert turntable.views[1].svg == model.render(azimuth_deg=45)
    animated = model.turntable("png", azimuth_step_deg=60, scale=0.25, frame_ms=200)
    frames = animated.image()
    assert getattr(frames, "n_frames", 1) == 3 and frames.size == (width // 4, height // 4)


def test_model_files_names_and_deletion(client: Client, trained: Trained) -> None:
    file = trained.model.file()
    imported = client.import_model(file)
    assert imported.id != trained.model.id and imported.info.job_id is None
    assert imported.rename("the example scene").name == "the example scene"
    listed = client.models(order="desc", limit=100).items
    assert [m.name for m in listed if m.id == imported.id] == ["the example scene"]
    assert all(m.config is None for m in listed)
    assert imported.rename(None).name is None
    assert imported.render() == trained.model.render()
    imported.delete()
    with pytest.raises(NotFound):
        client.model(imported.id)


def test_camera_fit(client: Client, trained: Trained) -> None:
    fit = client.fit_camera(trained.mesh, EXAMPLES / "sketch.svg", view_direction=(0.6, 0.4, 1))
    assert fit.camera["image"] == CAMERA["image"] and fit.residual < 0.02
    assert 0 <= fit.confidence <= 1 and fit.seconds > 0
    assert fit.fov_profile.ndim == 2 and fit.fov_profile.shape[1] == 2
    # The fitted camera is camera JSON: it draws.
    assert client.contours(trained.mesh, fit.camera).startswith("<svg")


def test_errors_are_typed_with_the_problem_document(client: Client, trained: Trained) -> None:
    with pytest.raises(BadRequest) as bad:
        trained.model.render(azimuth_deg=1e308)
    error = bad.value
    assert (error.status, error.title, error.type) == (400, "Bad Request", "about:blank")
    assert "azimuth_deg" in error.detail and "±360" in error.detail
    with pytest.raises(NotFound) as missing:
        client.model(str(uuid.uuid4()))
    assert missing.value.status == 404 and "does not exist" in missing.value.detail
    with pytest.raises(BadRequest):
        trained.job.refresh(wait=99)
    with pytest.raises(UnprocessableEntity) as invalid:
        client.contours(trained.mesh, {**CAMERA, "image": {"width": 0, "height": 1}})
    assert invalid.value.status == 422 and "image.width" in invalid.value.detail
    with pytest.raises(UnprocessableEntity):
        client.upload_mesh(b"not an OBJ")
    # Ids are quoted whole: this names no model, not another route.
    with pytest.raises(NotFound):
        client.model("../meshes")
    assert isinstance(bad.value, ApiError)


def test_an_idempotency_key_gives_the_first_answer_again(
    client: Client, trained: Trained
) -> None:
    key = str(uuid.uuid4())
    sketch = EXAMPLES / "sketch.svg"
    first = client.train(trained.mesh, sketch, CAMERA, config=QUICK, idempotency_key=key)
    again = client.train(trained.mesh, sketch, CAMERA, config=QUICK, idempotency_key=key)
    assert again.id == first.id
    with pytest.raises(UnprocessableEntity) as other:
        client.train(trained.mesh, sketch, CAMERA, config=LONG, idempotency_key=key)
    assert "Idempotency-Key" in other.value.detail
    # Without a key of the caller's, each call is a new job.
    fresh = client.train(trained.mesh, sketch, CAMERA, config=QUICK)
    assert fresh.id != first.id
    page = client.training_jobs(order="desc", limit=2)
    assert [j.id for j in page.items] == [fresh.id, first.id] and page.next_cursor is not None
    for job in (first, fresh):
        job.cancel()
        job.wait(timeout=60)


class Recording(httpx.HTTPTransport):
    """The real transport, remembering what went out and what came back."""

    def __init__(self) -> None:
        super().__init__()
        self.sent: list[tuple[str, str | None, int]] = []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        response = super().handle_request(request)
        key = request.headers.get("idempotency-key")
        self.sent.append((request.url.path, key, response.status_code))
        return response


def test_tokens_and_a_full_queue(token_server: Server, monkeypatch: pytest.MonkeyPatch) -> None:
    with Client(token_server.url) as anonymous, pytest.raises(Unauthorized) as missing:
        anonymous.meshes()
    with Client(token_server.url, token="wrong") as wrong, pytest.raises(Unauthorized) as bad:
        wrong.meshes()
    assert missing.value.status == bad.value.status == 401
    assert missing.value.detail != bad.value.detail  # missing and wrong, told apart
    # The queue holds one job, which no worker takes: the next is a 429 with Retry-After 30.
    recording = Recording()
    inputs = (EXAMPLES / "scene.obj", EXAMPLES / "sketch.svg", CAMERA)

    def posts() -> list[tuple[str | None, int]]:
        sent = [(key, status) for path, key, status in recording.sent if path == "/v1/training-jobs"]
        recording.sent.clear()
        return sent

    # Beyond the policy's longest wait: raised at once, saying when to come back.
    short = RetryPolicy(max_retries=2, max_wait=10)
    with Client(token_server.url, token=TOKEN, retry=short, transport=recording) as hp:
        assert hp.meshes().items == ()
        queued = hp.train(*inputs)
        recording.sent.clear()
        with pytest.raises(TooManyRequests) as full:
            hp.train(*inputs)
        assert full.value.status == 429 and full.value.retry_after == 30
        assert [status for _, status in posts()] == [429]
        # Within it: waited out (here without waiting) and sent again with the same key,
        # twice, then raised.
        waits: list[float] = []
        monkeypatch.setattr(sync_module, "_sleep", waits.append)
        hp.retry = RetryPolicy(max_retries=2, max_wait=60)
        with pytest.raises(TooManyRequests):
            hp.train(*inputs)
        assert queued.cancel().status == "cancelled"
    sent = posts()
    assert len(sent) == 3 and {status for _, status in sent} == {429} and waits == [30.0, 30.0]
    assert len({key for key, _ in sent}) == 1 and sent[0][0] is not None


def test_pages_follow_their_cursors(client: Client, trained: Trained) -> None:
    client.upload_mesh(Tetrahedron())
    page = client.meshes(limit=1)
    assert len(page.items) == 1 and page.next_cursor is not None
    following = client.meshes(limit=1, cursor=page.next_cursor)
    assert following.items[0].id != page.items[0].id
    succeeded = client.training_jobs(status="succeeded", limit=100).items
    assert trained.job.id in [j.id for j in succeeded]
    assert all(j.status == "succeeded" for j in succeeded)
