"""Python client of the human-perspective service.

    from human_perspective import Client

    with Client("http://127.0.0.1:8080") as hp:
        job = hp.train("scene.obj", "sketch.svg", "camera.json")
        for event in job.events():
            print(event.progress.status, f"{event.progress.progress:.0%}")
        model = job.model()
        model.render("png", azimuth_deg=45).save("view-045.png")

`AsyncClient` is the same, awaited. Errors are `ApiError`s (`status`, `title`, `detail`),
one subclass per common status.
"""

from ._async import AsyncClient, AsyncModelHandle, AsyncTrainingJobHandle
from ._core import RetryPolicy
from ._inputs import CameraInput, FileInput, MeshArrays, MeshInput, SketchInput
from ._routes import ROUTES, Route
from ._sync import DEFAULT_URL, Client, ModelHandle, TrainingJobHandle
from .errors import (
    ApiError,
    BadRequest,
    Conflict,
    EventStreamError,
    HumanPerspectiveError,
    InsufficientStorage,
    MethodNotAllowed,
    NotFound,
    PayloadTooLarge,
    RequestTimeout,
    ServerError,
    ServiceUnavailable,
    TooManyRequests,
    TrainingFailed,
    Unauthorized,
    UnprocessableEntity,
    UnsupportedMediaType,
    WaitTimeout,
)
from .options import (
    CameraFitOptions,
    RenderOptions,
    TrainOptions,
    TurntableOptions,
    ViewOptions,
)
from .resources import (
    ApiWarning,
    CameraFit,
    CameraFitAlternative,
    Curve,
    Drawing,
    ImageSize,
    LossTerms,
    Mesh,
    Model,
    Page,
    Png,
    TrainingEvent,
    TrainingJob,
    TrainingJobAttempt,
    TrainingProgress,
    Turntable,
    TurntableView,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_URL",
    "ROUTES",
    "ApiError",
    "ApiWarning",
    "AsyncClient",
    "AsyncModelHandle",
    "AsyncTrainingJobHandle",
    "BadRequest",
    "CameraFit",
    "CameraFitAlternative",
    "CameraFitOptions",
    "CameraInput",
    "Client",
    "Conflict",
    "Curve",
    "Drawing",
    "EventStreamError",
    "FileInput",
    "HumanPerspectiveError",
    "ImageSize",
    "InsufficientStorage",
    "LossTerms",
    "Mesh",
    "MeshArrays",
    "MeshInput",
    "MethodNotAllowed",
    "Model",
    "ModelHandle",
    "NotFound",
    "Page",
    "PayloadTooLarge",
    "Png",
    "RenderOptions",
    "RequestTimeout",
    "RetryPolicy",
    "Route",
    "ServerError",
    "ServiceUnavailable",
    "SketchInput",
    "TooManyRequests",
    "TrainOptions",
    "TrainingEvent",
    "TrainingFailed",
    "TrainingJob",
    "TrainingJobAttempt",
    "TrainingJobHandle",
    "TrainingProgress",
    "Turntable",
    "TurntableOptions",
    "TurntableView",
    "Unauthorized",
    "UnprocessableEntity",
    "UnsupportedMediaType",
    "ViewOptions",
    "WaitTimeout",
]
