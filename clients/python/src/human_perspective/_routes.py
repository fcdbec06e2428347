"""Every route the client calls, in one table.

The request builder (`_core.Call`) takes its method, path and allowed query parameters
from here and refuses anything else, and `tests/test_drift.py` checks this table against
the repository's `openapi.yaml` in both directions (and the requests the client really
sends against the document), so the client cannot drift from the API unnoticed.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Route:
    """One operation of the API, named by the document's `operationId`."""

    operation: str
    method: str
    path: str
    query: tuple[str, ...] = ()
    idempotent: bool = False
    """Whether the client sends an `Idempotency-Key` (the creating POSTs)."""

    @property
    def repeatable(self) -> bool:
        """Whether sending it twice does what sending it once does, so a request whose answer
        was lost may be sent again: reads, the keyed creating calls, and the calls below."""
        return self.idempotent or self.method in ("GET", "HEAD") or self.operation in _REPEATABLE


# Calls that change nothing the second time: a cancel, a rename to the same name, and the
# POSTs that only compute (a render in a camera, a camera fit, contours).
_REPEATABLE = frozenset(
    {"cancelTrainingJob", "updateModel", "renderModelWithCamera", "fitCamera", "drawContours"}
)


_PAGE = ("limit", "cursor", "order")
_VIEW = ("azimuth_deg", "elevation_deg", "mesh_id", "placement", "turn_deg", "layers")

_ALL = (
    Route("healthz", "GET", "/healthz"),
    Route("readyz", "GET", "/readyz"),
    Route("listMeshes", "GET", "/v1/meshes", _PAGE),
    Route("createMesh", "POST", "/v1/meshes", idempotent=True),
    Route("getMesh", "GET", "/v1/meshes/{id}"),
    Route("deleteMesh", "DELETE", "/v1/meshes/{id}"),
    Route("listTrainingJobs", "GET", "/v1/training-jobs", _PAGE + ("status",)),
    Route("createTrainingJob", "POST", "/v1/training-jobs", idempotent=True),
    Route("getTrainingJob", "GET", "/v1/training-jobs/{id}", ("wait",)),
    Route("deleteTrainingJob", "DELETE", "/v1/training-jobs/{id}"),
    Route("cancelTrainingJob", "POST", "/v1/training-jobs/{id}/cancel"),
    Route("trainingJobEvents", "GET", "/v1/training-jobs/{id}/events"),
    Route("trainingJobAttempts", "GET", "/v1/training-jobs/{id}/attempts"),
    Route("listModels", "GET", "/v1/models", _PAGE),
    Route("importModel", "POST", "/v1/models", idempotent=True),
    Route("getModel", "GET", "/v1/models/{id}"),
    Route("deleteModel", "DELETE", "/v1/models/{id}"),
    Route("updateModel", "PATCH", "/v1/models/{id}"),
    Route("downloadModel", "GET", "/v1/models/{id}/file"),
    Route("renderModel", "GET", "/v1/models/{id}/render", _VIEW + ("format", "scale")),
    Route("renderModelWithCamera", "POST", "/v1/models/{id}/render"),
    Route(
        "renderTurntable",
        "GET",
        "/v1/models/{id}/turntable",
        ("azimuth_from_deg", "azimuth_to_deg", "azimuth_step_deg")
        + _VIEW[1:]
        + ("format", "scale", "frame_ms"),
    ),
    Route("fitCamera", "POST", "/v1/camera-fits"),
    Route("drawContours", "POST", "/v1/contours"),
)

ROUTES: dict[str, Route] = {route.operation: route for route in _ALL}

# Operations of the document the client does not call, each with the reason. Empty: every
# `/v1` operation is reachable. (`/metrics` and `/openapi.yaml` are outside `/v1`: for
# Prometheus and tools, not for this client.)
EXCLUDED: dict[str, str] = {}
