"""Every operation of the API as a function that builds its `Call`: the parameters as the
clients take them, the request as the service reads it, and how the answer is decoded.
`Client` and `AsyncClient` only send these."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any, Literal, TypeVar, Union

import httpx
from typing_extensions import Unpack

from . import _inputs as inputs
from ._core import Call, call, text
from ._inputs import CameraInput, FileInput, MeshInput, SketchInput
from .options import CameraFitOptions, RenderOptions, TrainOptions, TurntableOptions, ViewOptions
from .resources import (
    CameraFit,
    Drawing,
    Mesh,
    Model,
    Page,
    Png,
    TrainingJob,
    TrainingJobAttempt,
    Turntable,
)

T = TypeVar("T")

Order = Literal["asc", "desc"]
RenderFormat = Literal["svg", "json", "png"]
TurntableFormat = Literal["json", "png"]
ContoursFormat = Literal["svg", "json"]
Rendered = Union[str, Drawing, Png]


def _json(make: Callable[[Any], T]) -> Callable[[httpx.Response], T]:
    return lambda response: make(response.json())


def _page(item: Callable[[Any], T]) -> Callable[[httpx.Response], Page[T]]:
    return lambda response: Page.from_json(response.json(), item)


def _nothing(response: httpx.Response) -> None:
    return None


def _status(response: httpx.Response) -> dict[str, Any]:
    body: dict[str, Any] = response.json()
    return body


def _rendered(format: str) -> Callable[[httpx.Response], Rendered]:
    if format == "png":
        return lambda response: Png(response.content)
    if format == "json":
        return lambda response: Drawing.from_json(response.json())
    return lambda response: response.text


def _mesh_fields(mesh: MeshInput | Mesh) -> tuple[dict[str, str], list[tuple[str, inputs.Part]]]:
    """A stored mesh goes as `mesh_id`, anything else is uploaded as `mesh`."""
    if isinstance(mesh, Mesh):
        return {"mesh_id": mesh.id}, []
    return {}, [("mesh", inputs.mesh_part(mesh))]


def _size(value: str | tuple[int, int] | None) -> str | None:
    if value is None or isinstance(value, str):
        return value
    return f"{value[0]}x{value[1]}"


def _optional(value: Any) -> str | None:
    return None if value is None else text(value)


# --- Probes ----------------------------------------------------------------------------


def healthz() -> Call[dict[str, Any]]:
    return call("healthz", _status)


def readyz() -> Call[dict[str, Any]]:
    return call("readyz", _status)


# --- Meshes ----------------------------------------------------------------------------


def list_meshes(limit: int | None, cursor: str | None, order: Order | None) -> Call[Page[Mesh]]:
    query = {"limit": limit, "cursor": cursor, "order": order}
    return call("listMeshes", _page(Mesh.from_json), query=query)


def create_mesh(mesh: MeshInput, up: str | None, idempotency_key: str | None) -> Call[Mesh]:
    return call(
        "createMesh",
        _json(Mesh.from_json),
        data={"up": up},
        files=[("mesh", inputs.mesh_part(mesh))],
        idempotency_key=idempotency_key,
    )


def get_mesh(id: str) -> Call[Mesh]:
    return call("getMesh", _json(Mesh.from_json), id=id)


def delete_mesh(id: str) -> Call[None]:
    return call("deleteMesh", _nothing, id=id)


# --- Training jobs ---------------------------------------------------------------------


def list_training_jobs(
    limit: int | None, cursor: str | None, order: Order | None, status: str | None
) -> Call[Page[TrainingJob]]:
    query = {"limit": limit, "cursor": cursor, "order": order, "status": status}
    return call("listTrainingJobs", _page(TrainingJob.from_json), query=query)


def create_training_job(
    mesh: MeshInput | Mesh,
    sketch: SketchInput | Sequence[SketchInput],
    camera: CameraInput | Sequence[CameraInput] | None,
    **options: Unpack[TrainOptions],
) -> Call[TrainingJob]:
    mesh_data, files = _mesh_fields(mesh)
    files += [("sketch", inputs.sketch_part(s)) for s in inputs.several(sketch)]
    cameras = None if camera is None else [inputs.camera_text(c) for c in inputs.several(camera)]
    config = options.get("config")
    data: dict[str, str | list[str] | None] = {
        **mesh_data,
        "camera": cameras,
        "config": config if config is None or isinstance(config, str) else json.dumps(config),
        "name": options.get("name"),
        "up": options.get("up"),
        "image": _size(options.get("image")),
        "projection": options.get("projection"),
        "fov_y_deg": _optional(options.get("fov_y_deg")),
        "min_fit_confidence": _optional(options.get("min_fit_confidence")),
        "rescale_sketch": _optional(options.get("rescale_sketch")),
    }
    return call(
        "createTrainingJob",
        _json(TrainingJob.from_json),
        data=data,
        files=files,
        idempotency_key=options.get("idempotency_key"),
    )


def get_training_job(id: str, wait: int | None = None) -> Call[TrainingJob]:
    return call("getTrainingJob", _json(TrainingJob.from_json), id=id, query={"wait": wait})


def delete_training_job(id: str) -> Call[None]:
    return call("deleteTrainingJob", _nothing, id=id)


def cancel_training_job(id: str) -> Call[TrainingJob]:
    return call("cancelTrainingJob", _json(TrainingJob.from_json), id=id)


def training_job_events(id: str) -> Call[None]:
    """Sent streamed: the clients read the body line by line (`_core.EventFollower`)."""
    return call("trainingJobEvents", _nothing, id=id)


def training_job_attempts(id: str) -> Call[tuple[TrainingJobAttempt, ...]]:
    def attempts(body: Any) -> tuple[TrainingJobAttempt, ...]:
        return tuple(TrainingJobAttempt.from_json(a) for a in body["items"])

    return call("trainingJobAttempts", _json(attempts), id=id)


# --- Models ----------------------------------------------------------------------------


def list_models(limit: int | None, cursor: str | None, order: Order | None) -> Call[Page[Model]]:
    query = {"limit": limit, "cursor": cursor, "order": order}
    return call("listModels", _page(Model.from_json), query=query)


def import_model(file: FileInput, idempotency_key: str | None) -> Call[Model]:
    return call(
        "importModel",
        _json(Model.from_json),
        files=[("model", inputs.file_part(file, "model.hpm"))],
        idempotency_key=idempotency_key,
    )


def get_model(id: str) -> Call[Model]:
    return call("getModel", _json(Model.from_json), id=id)


def delete_model(id: str) -> Call[None]:
    return call("deleteModel", _nothing, id=id)


def update_model(id: str, name: str | None) -> Call[Model]:
    return call("updateModel", _json(Model.from_json), id=id, json={"name": name})


def download_model(id: str) -> Call[bytes]:
    return call("downloadModel", lambda response: response.content, id=id)


def _view(options: ViewOptions, format: str) -> dict[str, Any]:
    """The parameters renders and turntables share, as the API names them."""
    mesh = options.get("mesh")
    return {
        "elevation_deg": options.get("elevation_deg"),
        "mesh_id": None if mesh is None else inputs.mesh_id(mesh),
        "placement": options.get("placement"),
        "turn_deg": _optional(options.get("turn_deg")),
        "layers": _optional(options.get("layers")),
        "format": format,
        "scale": options.get("scale"),
    }


def render(id: str, format: RenderFormat, **options: Unpack[RenderOptions]) -> Call[Rendered]:
    """A view: in the training camera (GET), or in `camera` (POST, the same parameters in
    its JSON body)."""
    view = {"azimuth_deg": options.get("azimuth_deg"), **_view(options, format)}
    camera = options.get("camera")
    if camera is None:
        return call("renderModel", _rendered(format), id=id, query=view)
    body = {"camera": inputs.camera_json(camera)}
    body.update((k, v) for k, v in view.items() if v is not None)
    return call("renderModelWithCamera", _rendered(format), id=id, json=body)


def turntable(
    id: str, format: TurntableFormat, **options: Unpack[TurntableOptions]
) -> Call[Turntable | Png]:
    query = {
        "azimuth_from_deg": options.get("azimuth_from_deg"),
        "azimuth_to_deg": options.get("azimuth_to_deg"),
        "azimuth_step_deg": options.get("azimuth_step_deg"),
        **_view(options, format),
        "frame_ms": options.get("frame_ms"),
    }
    decode: Callable[[httpx.Response], Turntable | Png]
    if format == "png":
        decode = lambda response: Png(response.content)  # noqa: E731
    else:
        decode = _json(Turntable.from_json)
    return call("renderTurntable", decode, id=id, query=query)


# --- Cameras and drawings --------------------------------------------------------------


def fit_camera(
    mesh: MeshInput | Mesh, sketch: SketchInput, **options: Unpack[CameraFitOptions]
) -> Call[CameraFit]:
    mesh_data, files = _mesh_fields(mesh)
    files.append(("sketch", inputs.sketch_part(sketch)))
    initial = options.get("initial_camera")
    data: dict[str, str | list[str] | None] = {
        **mesh_data,
        "image": _size(options.get("image")),
        "initial_camera": None if initial is None else inputs.camera_text(initial),
        "view_direction": _optional(options.get("view_direction")),
        "projection": options.get("projection"),
        "fov_y_deg": _optional(options.get("fov_y_deg")),
        "seed": _optional(options.get("seed")),
    }
    return call("fitCamera", _json(CameraFit.from_json), data=data, files=files)


def contours(mesh: Mesh | str, camera: CameraInput, format: ContoursFormat) -> Call[str | Drawing]:
    body = {"mesh_id": inputs.mesh_id(mesh), "camera": inputs.camera_json(camera), "format": format}
    decode: Callable[[httpx.Response], Any] = _rendered(format)
    return call("drawContours", decode, json=body)
