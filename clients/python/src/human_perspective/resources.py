"""The service's resources as typed, immutable values, read from its JSON.

Field names are the API's. Every value keeps the JSON it was read from in `raw` (fields a
newer server adds are there too); curves' points are numpy arrays.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, Literal, TypeVar

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from os import PathLike

    from PIL import Image

Points = npt.NDArray[np.float64]
"""An `(n, 2)` array of image points (pixels) or `(n, 3)` of surface points."""

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
ENDED: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})

T = TypeVar("T")
Json = Mapping[str, Any]


def _time(text: Any) -> datetime | None:
    if text is None:
        return None
    # RFC 3339 with `Z`, which `fromisoformat` reads only from Python 3.11 on.
    return datetime.fromisoformat(str(text).replace("Z", "+00:00"))


def _required_time(text: Any) -> datetime:
    value = _time(text)
    if value is None:
        raise ValueError("a timestamp the API always sends is null")
    return value


def _float(value: Any) -> float | None:
    return None if value is None else float(value)


def _int(value: Any) -> int | None:
    return None if value is None else int(value)


def _points(rows: Sequence[Sequence[float]], width: int) -> Points:
    array = np.asarray(rows, dtype=np.float64)
    return array.reshape(-1, width) if array.size == 0 else array


@dataclass(frozen=True)
class Mesh:
    """A stored mesh (`POST /v1/meshes`): its id is the SHA-256 of its OBJ bytes."""

    id: str
    bytes: int
    vertices: int
    faces: int
    file_name: str | None
    up_axis: str
    created_at: datetime
    raw: Json = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Json) -> Mesh:
        return cls(
            id=d["id"],
            bytes=int(d["bytes"]),
            vertices=int(d["vertices"]),
            faces=int(d["faces"]),
            file_name=d.get("file_name"),
            up_axis=d.get("up_axis", "+y"),
            created_at=_required_time(d["created_at"]),
            raw=d,
        )


@dataclass(frozen=True)
class LossTerms:
    """The five unweighted loss terms of one iteration (null when not finite)."""

    data: float | None
    shape: float | None
    slope: float | None
    smoothness: float | None
    depth: float | None

    @classmethod
    def from_json(cls, d: Json | None) -> LossTerms | None:
        if d is None:
            return None
        return cls(*(_float(d.get(k)) for k in ("data", "shape", "slope", "smoothness", "depth")))


@dataclass(frozen=True)
class TrainingProgress:
    """The fields of a job that move while it trains: a `progress` event's data."""

    status: JobStatus
    stage: str | None
    progress: float
    """Fraction of the training's iterations done, 0 to 1."""
    iteration: int | None
    iterations: int | None
    loss: float | None
    loss_terms: LossTerms | None

    @classmethod
    def from_json(cls, d: Json) -> TrainingProgress:
        return cls(
            status=d["status"],
            stage=d.get("stage"),
            progress=float(d.get("progress", 0.0)),
            iteration=_int(d.get("iteration")),
            iterations=_int(d.get("iterations")),
            loss=_float(d.get("loss")),
            loss_terms=LossTerms.from_json(d.get("loss_terms")),
        )

    @property
    def ended(self) -> bool:
        return self.status in ENDED


@dataclass(frozen=True)
class TrainingJob:
    """A training job and its progress (`GET /v1/training-jobs/{id}`)."""

    id: str
    name: str | None
    status: JobStatus
    mesh_id: str
    stage: str | None
    progress: float
    loss: float | None
    iteration: int | None
    iterations: int | None
    loss_terms: LossTerms | None
    attempts: int
    error: str | None
    model_id: str | None
    training_seconds: float
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime
    raw: Json = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Json) -> TrainingJob:
        p = TrainingProgress.from_json(d)
        return cls(
            id=d["id"],
            name=d.get("name"),
            status=p.status,
            mesh_id=d["mesh_id"],
            stage=p.stage,
            progress=p.progress,
            loss=p.loss,
            iteration=p.iteration,
            iterations=p.iterations,
            loss_terms=p.loss_terms,
            attempts=int(d.get("attempts", 0)),
            error=d.get("error"),
            model_id=d.get("model_id"),
            training_seconds=float(d.get("training_seconds", 0.0)),
            created_at=_required_time(d["created_at"]),
            started_at=_time(d.get("started_at")),
            finished_at=_time(d.get("finished_at")),
            updated_at=_required_time(d["updated_at"]),
            raw=d,
        )

    @property
    def ended(self) -> bool:
        """Succeeded, failed or cancelled."""
        return self.status in ENDED

    @property
    def training_progress(self) -> TrainingProgress:
        return TrainingProgress(
            self.status,
            self.stage,
            self.progress,
            self.iteration,
            self.iterations,
            self.loss,
            self.loss_terms,
        )


@dataclass(frozen=True)
class TrainingEvent:
    """One event of a job's stream: `progress` whenever it changed, then `end` with the job."""

    event: Literal["progress", "end"]
    progress: TrainingProgress
    job: TrainingJob | None
    """The whole job, on `end` only."""
    id: str | None = None


@dataclass(frozen=True)
class TrainingJobAttempt:
    """One start of a job: which replica ran it, when, and how it ended."""

    attempt: int
    replica: str
    started_at: datetime
    ended_at: datetime | None
    outcome: str | None

    @classmethod
    def from_json(cls, d: Json) -> TrainingJobAttempt:
        return cls(
            attempt=int(d["attempt"]),
            replica=d["replica"],
            started_at=_required_time(d["started_at"]),
            ended_at=_time(d.get("ended_at")),
            outcome=d.get("outcome"),
        )


@dataclass(frozen=True)
class ApiWarning:
    """A result delivered with a reservation (the API's `Warning`): a code and a sentence."""

    code: str
    message: str

    @classmethod
    def from_json(cls, d: Json) -> ApiWarning:
        return cls(code=d["code"], message=d.get("message", ""))


def _warnings(items: Any) -> tuple[ApiWarning, ...]:
    return tuple(ApiWarning.from_json(w) for w in items or ())


@dataclass(frozen=True)
class Model:
    """A stored model's metadata and metrics. `config` is None in lists (`models()`)."""

    id: str
    name: str | None
    kind: str
    mesh_id: str
    up_axis: str
    training_camera: Json
    camera_fit: Json | None
    warnings: tuple[ApiWarning, ...]
    metrics: Json
    job_id: str | None
    has_sketch: bool
    bytes: int
    created_at: datetime
    config: Json | None
    raw: Json = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Json) -> Model:
        return cls(
            id=d["id"],
            name=d.get("name"),
            kind=d.get("kind", ""),
            mesh_id=d["mesh_id"],
            up_axis=d.get("up_axis", "+y"),
            training_camera=d["training_camera"],
            camera_fit=d.get("camera_fit"),
            warnings=_warnings(d.get("warnings")),
            metrics=d.get("metrics") or {},
            job_id=d.get("job_id"),
            has_sketch=bool(d.get("has_sketch", False)),
            bytes=int(d.get("bytes", 0)),
            created_at=_required_time(d["created_at"]),
            config=d.get("config"),
            raw=d,
        )


@dataclass(frozen=True)
class CameraFitAlternative:
    camera: Json
    residual: float


@dataclass(frozen=True)
class CameraFit:
    """A fitted camera (`POST /v1/camera-fits`). `camera` is camera JSON, ready to train."""

    camera: Json
    residual: float
    confidence: float
    alternatives: tuple[CameraFitAlternative, ...]
    seconds: float
    fov_interval_deg: tuple[float, float] | None
    fov_profile: Points
    """`(n, 2)`: `[fov_y_deg, residual]` along the dolly-zoom family."""
    warnings: tuple[ApiWarning, ...]
    raw: Json = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Json) -> CameraFit:
        interval = d.get("fov_interval_deg")
        return cls(
            camera=d["camera"],
            residual=float(d["residual"]),
            confidence=float(d["confidence"]),
            alternatives=tuple(
                CameraFitAlternative(a["camera"], float(a["residual"]))
                for a in d.get("alternatives", ())
            ),
            seconds=float(d.get("seconds", 0.0)),
            fov_interval_deg=(float(interval[0]), float(interval[1])) if interval else None,
            fov_profile=_points(d.get("fov_profile") or [], 2),
            warnings=_warnings(d.get("warnings")),
            raw=d,
        )


@dataclass(frozen=True)
class ImageSize:
    width: int
    height: int


@dataclass(frozen=True)
class Curve:
    """One drawn curve: image points `(n, 2)`, the surface points they depict `(n, 3)` and,
    in a render, their analytic projections `(n, 2)` (None in contours)."""

    kind: str
    """`silhouette`, `crease` or `boundary`."""
    closed: bool
    points: Points
    points3d: Points
    analytic_points: Points | None

    @classmethod
    def from_json(cls, d: Json) -> Curve:
        analytic = d.get("analytic_points")
        return cls(
            kind=d["kind"],
            closed=bool(d["closed"]),
            points=_points(d["points"], 2),
            points3d=_points(d["points3d"], 3),
            analytic_points=None if analytic is None else _points(analytic, 2),
        )


@dataclass(frozen=True)
class Drawing:
    """A render (or contours) as JSON: the image's size and its curves."""

    image: ImageSize
    sample_spacing_px: float
    curves: tuple[Curve, ...]
    raw: Json = field(repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Json) -> Drawing:
        image = d["image"]
        return cls(
            image=ImageSize(int(image["width"]), int(image["height"])),
            sample_spacing_px=float(d["sample_spacing_px"]),
            curves=tuple(Curve.from_json(c) for c in d["curves"]),
            raw=d,
        )


@dataclass(frozen=True)
class TurntableView:
    azimuth_deg: float
    elevation_deg: float
    svg: str


@dataclass(frozen=True)
class Turntable:
    """Several views of a model, in azimuth order, each the single render's SVG."""

    views: tuple[TurntableView, ...]

    @classmethod
    def from_json(cls, d: Json) -> Turntable:
        return cls(
            tuple(
                TurntableView(float(v["azimuth_deg"]), float(v["elevation_deg"]), v["svg"])
                for v in d["views"]
            )
        )


class Png(bytes):
    """A PNG picture's bytes (a render, or a turntable's animated PNG)."""

    def image(self) -> Image.Image:
        """The picture as a PIL image (`pip install 'human-perspective-client[image]'`)."""
        try:
            from PIL import Image
        except ImportError as e:
            raise ImportError(
                "Png.image() needs Pillow: pip install 'human-perspective-client[image]'"
            ) from e
        return Image.open(io.BytesIO(self))

    def save(self, path: str | PathLike[str]) -> Path:
        """Writes the bytes to `path`; returns it."""
        target = Path(path)
        target.write_bytes(self)
        return target


@dataclass(frozen=True)
class Page(Generic[T]):
    """One page of a list; pass `next_cursor` as `cursor` for the next (None: the last)."""

    items: tuple[T, ...]
    next_cursor: str | None

    @classmethod
    def from_json(cls, d: Json, item: Callable[[Json], T]) -> Page[T]:
        return cls(tuple(item(i) for i in d["items"]), d.get("next_cursor"))
