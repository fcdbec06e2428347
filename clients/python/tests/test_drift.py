"""The client against the API's document, `openapi.yaml` at the repository's root, both ways:
the client's route table is in the document, every `/v1` operation of the document is
in the table (or excluded with a reason), and — so that the table cannot lie — every
request the client really sends, for every one of its methods, is one the document
declares: its operation, its query parameters, its body's media type and fields, and its
`Idempotency-Key`."""

from __future__ import annotations

import inspect
import json
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import httpx
import pytest
import yaml
from conftest import REPO

import human_perspective as hp
from human_perspective import ROUTES, Client, TrainingJob, ViewOptions
from human_perspective._routes import EXCLUDED

DOCUMENT: dict[str, Any] = yaml.safe_load((REPO / "openapi.yaml").read_text())
METHODS = ("get", "post", "put", "patch", "delete")


def operations() -> dict[str, tuple[str, str, dict[str, Any]]]:
    """The document's operations by `operationId`: method, path, operation."""
    found = {}
    for path, item in DOCUMENT["paths"].items():
        for method in METHODS:
            if method in item:
                found[item[method]["operationId"]] = (method.upper(), path, item[method])
    return found


OPERATIONS = operations()


def parameters(operation: dict[str, Any], where: str) -> set[str]:
    return {p["name"] for p in operation.get("parameters", []) if p["in"] == where}


def schema(ref_or_schema: dict[str, Any]) -> dict[str, Any]:
    ref = ref_or_schema.get("$ref")
    if ref is None:
        return ref_or_schema
    name = ref.removeprefix("#/components/schemas/")
    resolved: dict[str, Any] = DOCUMENT["components"]["schemas"][name]
    return resolved


def test_every_route_of_the_client_is_in_the_document() -> None:
    for name, route in ROUTES.items():
        assert name in OPERATIONS, f"{name}: no such operation in openapi.yaml"
        method, path, operation = OPERATIONS[name]
        assert (route.method, route.path) == (method, path), name
        undeclared = set(route.query) - parameters(operation, "query")
        assert not undeclared, f"{name}: query parameters {undeclared} are not in the document"
        declared_key = "Idempotency-Key" in parameters(operation, "header")
        assert route.idempotent == declared_key, f"{name}: Idempotency-Key"


def test_every_v1_operation_of_the_document_is_in_the_client() -> None:
    v1 = {name for name, (_, path, _) in OPERATIONS.items() if path.startswith("/v1/")}
    missing = v1 - set(ROUTES) - set(EXCLUDED)
    assert not missing, f"operations of openapi.yaml the client does not call: {sorted(missing)}"
    assert set(EXCLUDED) <= v1, "an exclusion names an operation the document no longer has"
    assert not set(EXCLUDED) & set(ROUTES), "an operation is both called and excluded"


# --- The tour: every method of the client, against a transport that checks each request --

MESH = {"id": "ab" * 32, "bytes": 10, "vertices": 3, "faces": 1, "file_name": "m.obj",
        "up_axis": "+y", "created_at": "2026-12-17T11:44:41.123Z"}  # fmt: skip
JOB = {"id": "7f1c2e9a-0000-4000-8000-000000000001", "name": None, "status": "succeeded",
       "mesh_id": "ab" * 32, "stage": "done", "progress": 1.0, "loss": 0.1, "iteration": 3,
       "iterations": 3, "loss_terms": {"data": 1, "shape": 0, "slope": 0, "smoothness": 0,
       "depth": 0}, "attempts": 1, "error": None,
       "model_id": "7f1c2e9a-0000-4000-8000-000000000002", "training_seconds": 1.0,
       "created_at": "2026-12-17T11:44:41.123Z", "started_at": "2026-12-17T11:44:41.123Z",
       "finished_at": "2026-12-17T11:44:42.123Z",
       "updated_at": "2026-12-17T11:44:42.123Z"}  # fmt: skip
MODEL = {"id": JOB["model_id"], "name": None, "kind": "deviation3d", "mesh_id": "ab" * 32,
         "up_axis": "+y", "training_camera": {}, "camera_fit": None,
         "warnings": [{"code": "no_alignment_gain", "message": "…"}], "metrics": {},
         "job_id": JOB["id"], "has_sketch": True, "bytes": 100,
         "created_at": "2026-12-17T11:44:42.123Z", "config": {}}  # fmt: skip
CURVE = {"kind": "silhouette", "closed": False, "points": [[1, 2], [3, 4]],
         "points3d": [[0, 0, 0], [1, 1, 1]], "analytic_points": [[1, 2], [3, 5]]}  # fmt: skip
DRAWING = {"image": {"width": 8, "height": 6}, "sample_spacing_px": 2.0, "curves": [CURVE]}
FIT = {"camera": {}, "residual": 0.01, "confidence": 0.9,
       "alternatives": [{"camera": {}, "residual": 0.012}], "seconds": 1.0,
       "fov_interval_deg": [30, 40], "fov_profile": [[30, 0.02], [35, 0.01]],
       "warnings": []}  # fmt: skip
PNG = b"\x89PNG\r\n\x1a\n"


def page(item: dict[str, Any]) -> dict[str, Any]:
    return {"items": [item], "next_cursor": None}


def answer(name: str, request: httpx.Request, body: Any) -> httpx.Response:
    """A well-formed answer of `name`'s success, for the client to decode."""
    fmt = request.url.params.get("format") or (body or {}).get("format")
    canned: dict[str, Any] = {
        "healthz": {"status": "ok"},
        "readyz": {"status": "ready"},
        "listMeshes": page(MESH),
        "createMesh": MESH,
        "getMesh": MESH,
        "listTrainingJobs": page(JOB),
        "createTrainingJob": {**JOB, "status": "queued", "model_id": None},
        "getTrainingJob": JOB,
        "cancelTrainingJob": JOB,
        "trainingJobAttempts": {"items": [{"attempt": 1, "replica": "r", "outcome": "succeeded",
                                           "started_at": JOB["started_at"],
                                           "ended_at": JOB["finished_at"]}]},  # fmt: skip
        "listModels": page(MODEL),
        "importModel": MODEL,
        "getModel": MODEL,
        "updateModel": MODEL,
        "fitCamera": FIT,
    }
    if name in canned:
        return httpx.Response(200, json=canned[name])
    if name.startswith("delete"):
        return httpx.Response(204)
    if name == "downloadModel":
        return httpx.Response(200, content=b"hpm")
    if name == "trainingJobEvents":
        progress = {k: JOB[k] for k in ("status", "stage", "progress", "iteration",
                                        "iterations", "loss", "loss_terms")}  # fmt: skip
        stream = f"event: progress\nid: 1\ndata: {json.dumps(progress)}\n\n"
        stream += f"event: end\nid: 2\ndata: {json.dumps(JOB)}\n\n"
        return httpx.Response(200, text=stream, headers={"content-type": "text/event-stream"})
    if name == "renderTurntable":
        if fmt == "png":
            return httpx.Response(200, content=PNG)
        return httpx.Response(200, json={"views": [{"azimuth_deg": 0, "elevation_deg": 0,
                                                    "svg": "<svg/>"}]})  # fmt: skip
    if fmt == "png":
        return httpx.Response(200, content=PNG)
    if fmt == "json":
        return httpx.Response(200, json=DRAWING)
    return httpx.Response(200, text="<svg/>")


class Checker:
    """The transport of the tour: matches each request to the document's operation and
    checks it against the operation's declaration."""

    def __init__(self) -> None:
        self.called: dict[str, int] = defaultdict(int)
        self.query_sent: dict[str, set[str]] = defaultdict(set)
        self.problems: list[str] = []
        self.patterns = [
            (re.compile("^" + re.sub(r"\{[^}]+\}", "[^/]+", path) + "$"), method, name)
            for name, (method, path, _) in OPERATIONS.items()
        ]

    def __call__(self, request: httpx.Request) -> httpx.Response:
        matches = [
            name
            for pattern, method, name in self.patterns
            if method == request.method and pattern.match(request.url.path)
        ]
        if len(matches) != 1:
            self.problems.append(f"{request.method} {request.url.path}: matches {matches}")
            return httpx.Response(404)
        (name,) = matches
        operation = OPERATIONS[name][2]
        self.called[name] += 1
        sent = set(request.url.params.keys())
        self.query_sent[name] |= sent
        if undeclared := sent - parameters(operation, "query"):
            self.problems.append(f"{name}: undeclared query parameters {sorted(undeclared)}")
        has_key = "idempotency-key" in request.headers
        if has_key != ("Idempotency-Key" in parameters(operation, "header")):
            self.problems.append(f"{name}: Idempotency-Key sent: {has_key}")
        body = self.check_body(name, operation, request)
        return answer(name, request, body)

    def check_body(self, name: str, operation: dict[str, Any], request: httpx.Request) -> Any:
        content = request.read()
        declared = operation.get("requestBody", {}).get("content", {})
        if not declared:
            if content:
                self.problems.append(f"{name}: a body, where the document declares none")
            return None
        media_type = request.headers.get("content-type", "").split(";")[0]
        if media_type not in declared:
            self.problems.append(f"{name}: body {media_type}, the document has {list(declared)}")
            return None
        fields_schema = schema(declared[media_type]["schema"])
        properties = set(fields_schema.get("properties", {}))
        if media_type == "multipart/form-data":
            sent = set(re.findall(rb'form-data; name="([^"]+)"', content))
            names = {n.decode() for n in sent}
            body = None
        else:
            body = json.loads(content)
            names = set(body)
        if undeclared := names - properties:
            self.problems.append(f"{name}: undeclared body fields {sorted(undeclared)}")
        if missing := set(fields_schema.get("required", ())) - names:
            self.problems.append(f"{name}: required body fields {sorted(missing)} not sent")
        return body


def tour(hp: Client, tmp_path: Path) -> None:
    """Every public method of the client and its handles, with every option."""
    obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    camera = {"image": {"width": 8, "height": 6}}
    hp.health()
    hp.ready()
    mesh = hp.upload_mesh(obj, up="+z", idempotency_key="k1")
    hp.mesh(mesh.id)
    hp.meshes(limit=5, cursor="c", order="desc")
    hp.delete_mesh(mesh)
    job = hp.train(
        obj,
        [b"<svg/>", {"strokes": []}],
        "auto",
        config={"seed": 1},
        name="n",
        up="+y",
        image=(8, 6),
        projection="perspective",
        fov_y_deg=35,
        min_fit_confidence=0.5,
        rescale_sketch=True,
        idempotency_key="k2",
    )
    hp.train(mesh, b"<svg/>", [camera, camera])
    hp.training_jobs(limit=5, cursor="c", order="asc", status="running")
    job = hp.training_job(job.id)
    hp.training_job(TrainingJob.from_json(JOB))
    job.refresh(wait=1)
    job.wait(timeout=5)
    assert [e.event for e in job.events()] == ["progress", "end"]
    job.cancel()
    job.attempts()
    model = job.model()
    job.delete()
    view: ViewOptions = {"elevation_deg": 5.0, "mesh": mesh, "placement": "training",
                            "turn_deg": (90, 5), "layers": ["deviated", "analytic"]}  # fmt: skip
    model.render(azimuth_deg=10, **view)
    model.render("json", azimuth_deg=10)
    model.render("png", azimuth_deg=10, scale=0.5)
    model.render("png", camera=camera, azimuth_deg=10, **view)
    model.turntable(azimuth_from_deg=-30, azimuth_to_deg=30, azimuth_step_deg=15, **view)
    model.turntable("png", scale=0.5, frame_ms=50)
    model.refresh()
    model.rename("x")
    (tmp_path / "m.hpm").write_bytes(model.file())
    hp.import_model(tmp_path / "m.hpm", idempotency_key="k3")
    model.delete()
    hp.models(limit=5, cursor="c", order="desc")
    hp.model(model.id)
    hp.fit_camera(
        obj,
        b"<svg/>",
        image="8x6",
        initial_camera=camera,
        view_direction=(0.6, 0.4, 1),
        projection="orthographic",
        fov_y_deg=30,
        seed=3,
    )
    hp.fit_camera(mesh, b"<svg/>")
    hp.contours(mesh, camera)
    hp.contours(mesh.id, camera, format="json")


def test_every_request_the_client_sends_is_one_the_document_declares(tmp_path: Path) -> None:
    checker = Checker()
    with Client("http://hp.test", transport=httpx.MockTransport(checker)) as hp:
        tour(hp, tmp_path)
    assert checker.problems == []
    # The tour reached every route of the table, and sent every query parameter it lists.
    assert set(checker.called) == set(ROUTES)
    for name, route in ROUTES.items():
        assert checker.query_sent[name] == set(route.query), name


def public(kind: type) -> set[str]:
    return {name for name, _ in inspect.getmembers(kind) if not name.startswith("_")}


@pytest.mark.parametrize(
    ("sync", "asynchronous"),
    [
        (hp.Client, hp.AsyncClient),
        (hp.TrainingJobHandle, hp.AsyncTrainingJobHandle),
        (hp.ModelHandle, hp.AsyncModelHandle),
    ],
)
def test_the_async_client_has_the_sync_ones_methods(sync: type, asynchronous: type) -> None:
    # `close` is `aclose` in async code, as in httpx.
    assert public(sync) - {"close"} == public(asynchronous) - {"aclose"}
    for name in public(sync) - {"close", "id", "status", "info"}:
        sync_signature = inspect.signature(getattr(sync, name))
        async_signature = inspect.signature(getattr(asynchronous, name))
        assert list(sync_signature.parameters) == list(async_signature.parameters), name
