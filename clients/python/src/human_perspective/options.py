"""The optional keyword arguments of the longer calls, one typed dict each, shared by the
sync and async clients (every key may be left out; the service's default applies)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypedDict, Union

from ._inputs import CameraInput
from .resources import Mesh

Placement = Literal["training", "file"]
TurnDeg = Union[float, str, tuple[float, float]]
"""`yaw` or `(yaw, pitch)` degrees."""
Layers = Union[str, Sequence[str]]
"""Some of `deviated` (black), `analytic` (orange), `sketch` (grey)."""


class TrainOptions(TypedDict, total=False):
    """`train(...)`'s options."""

    config: Mapping[str, Any] | str
    """Training configuration (a dict or its JSON); every field optional."""
    name: str
    """The job's label; its model takes it."""
    up: str
    """With an uploaded mesh: which way is up in the file (`+y` default, `+z`, `x,y,z`)."""
    image: str | tuple[int, int]
    """With an automatic camera: the sketch's image, `"WxH"` or `(w, h)`."""
    projection: Literal["perspective", "orthographic"]
    """With an automatic camera."""
    fov_y_deg: float
    """With an automatic camera: its vertical field of view, fixed instead of fitted."""
    min_fit_confidence: float
    """With an automatic camera: fail the job rather than train on a doubtful fit (0–1)."""
    rescale_sketch: bool
    """Scale a sketch drawn for another image size."""
    idempotency_key: str
    """The `Idempotency-Key` (default: a new UUID per call, kept across its retries)."""


class CameraFitOptions(TypedDict, total=False):
    """`fit_camera(...)`'s options."""

    image: str | tuple[int, int]
    initial_camera: CameraInput
    """A camera near the right one: the search stays within 35° of it."""
    view_direction: str | tuple[float, float, float]
    """Roughly where the eye is, from the object: the search stays within 35° of it."""
    projection: Literal["perspective", "orthographic"]
    fov_y_deg: float
    seed: int


class ViewOptions(TypedDict, total=False):
    """What renders and turntables share."""

    elevation_deg: float
    """Tip the object about the horizontal axis across the line of sight, degrees."""
    mesh: Mesh | str
    """Draw this uploaded mesh (or mesh id) instead of the training mesh."""
    placement: Placement
    turn_deg: TurnDeg
    layers: Layers
    scale: float
    """PNG only: the picture's size relative to the camera's image (0.25–4)."""


class RenderOptions(ViewOptions, total=False):
    """`render(...)`'s options."""

    azimuth_deg: float
    """Turn the object about its own up axis, degrees (±360)."""
    camera: CameraInput
    """Draw in this camera instead of the training camera."""


class TurntableOptions(ViewOptions, total=False):
    """`turntable(...)`'s options."""

    azimuth_from_deg: float
    azimuth_to_deg: float
    azimuth_step_deg: float
    frame_ms: int
    """PNG only: how long each frame is shown, milliseconds."""
