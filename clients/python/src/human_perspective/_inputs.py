"""What the client accepts as a mesh, a sketch, a camera or a model file, turned into the
bytes the service reads (with a file name for the multipart part)."""

from __future__ import annotations

import io
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol, Union, runtime_checkable

from .resources import Mesh


@runtime_checkable
class SupportsRead(Protocol):
    """An open binary file (or anything with `read() -> bytes`)."""

    def read(self, size: int = -1, /) -> bytes: ...


@runtime_checkable
class MeshArrays(Protocol):
    """A trimesh-like object: `vertices` `(n, 3)` and triangle (or polygon) `faces`,
    0-based indices into the vertices."""

    @property
    def vertices(self) -> Any: ...

    @property
    def faces(self) -> Any: ...


@runtime_checkable
class SupportsSave(Protocol):
    """A PIL-like image: `save(file, format)` writes it (sent as PNG)."""

    def save(self, fp: Any, format: Any = ..., /) -> Any: ...


FileInput = Union[str, "os.PathLike[str]", bytes, bytearray, memoryview, SupportsRead]
"""A path, the file's bytes, or an open binary file."""
MeshInput = Union[FileInput, MeshArrays]
"""An OBJ file (path, bytes, open file) or a trimesh-like object."""
SketchInput = Union[FileInput, Mapping[str, Any], SupportsSave]
"""SVG, stroke JSON, DifferSketching JSON, PNG or JPEG (path, bytes, open file), stroke
JSON as a dict, or a PIL image."""
CameraInput = Union[Mapping[str, Any], str, "os.PathLike[str]", bytes]
"""Camera JSON as a dict, a path to it, or its bytes (training also takes `"auto"`)."""

Part = tuple[str, bytes, str]
"""A multipart file: name, content, media type."""


def _read_file(value: FileInput, default_name: str) -> tuple[str, bytes]:
    if isinstance(value, (bytes, bytearray, memoryview)):
        return default_name, bytes(value)
    if isinstance(value, (str, os.PathLike)):
        if isinstance(value, str) and (value.lstrip()[:1] in ("<", "{") or "\n" in value):
            # A str is a path; content looks like this and comes as bytes.
            raise ValueError(
                "a str input is a file's path; give the file's content as bytes "
                f"(text.encode()), not {value[:30]!r}…"
            )
        path = Path(value)
        return path.name, path.read_bytes()
    if isinstance(value, SupportsRead):
        data = value.read()
        if not isinstance(data, bytes):
            raise TypeError("a file given as input must be open in binary mode ('rb')")
        name = getattr(value, "name", None)
        return (Path(name).name if isinstance(name, str) else default_name), data
    raise TypeError(f"expected a path, bytes or a binary file, got {type(value).__name__}")


def obj_text(vertices: Iterable[Iterable[float]], faces: Iterable[Iterable[int]]) -> bytes:
    """OBJ of a vertex array and 0-based faces (OBJ counts from 1)."""
    out = io.StringIO()
    for v in vertices:
        out.write("v " + " ".join(repr(float(c)) for c in v) + "\n")
    for f in faces:
        out.write("f " + " ".join(str(int(i) + 1) for i in f) + "\n")
    return out.getvalue().encode()


def mesh_part(mesh: MeshInput) -> Part:
    if isinstance(mesh, Mesh):
        # Its `vertices` and `faces` are counts, not arrays: say what to do instead.
        raise TypeError(
            f"mesh {mesh.id} is stored already: train and render with it as it is "
            "(upload_mesh takes an OBJ file, its bytes or arrays)"
        )
    if isinstance(mesh, MeshArrays) and not isinstance(mesh, (str, bytes, os.PathLike)):
        return "mesh.obj", obj_text(mesh.vertices, mesh.faces), "text/plain"
    name, data = _read_file(mesh, "mesh.obj")
    return name, data, "text/plain"


def _sniff(data: bytes) -> tuple[str, str]:
    """A file name and media type for a sketch's part (the service tells the format by the
    content; these only label the part)."""
    if data.startswith(b"\x89PNG"):
        return "sketch.png", "image/png"
    if data.startswith(b"\xff\xd8"):
        return "sketch.jpg", "image/jpeg"
    if data.lstrip()[:1] in (b"{", b"["):
        return "sketch.json", "application/json"
    return "sketch.svg", "image/svg+xml"


def sketch_part(sketch: SketchInput) -> Part:
    if isinstance(sketch, Mapping):
        return "sketch.json", json.dumps(sketch).encode(), "application/json"
    # Bytes first: a render's `Png` has a `save` of its own.
    if isinstance(sketch, SupportsSave) and not isinstance(sketch, (bytes, SupportsRead)):
        buffer = io.BytesIO()
        sketch.save(buffer, "PNG")
        return "sketch.png", buffer.getvalue(), "image/png"
    name, data = _read_file(sketch, "")
    sniffed, media_type = _sniff(data)
    return name or sniffed, data, media_type


def camera_text(camera: CameraInput) -> str:
    """Camera JSON text (a path is read; `"auto"` stays `auto`)."""
    if isinstance(camera, Mapping):
        return json.dumps(camera)
    if isinstance(camera, bytes):
        return camera.decode()
    if isinstance(camera, str) and camera.strip() == "auto":
        return "auto"
    if isinstance(camera, (str, os.PathLike)):
        return Path(camera).read_text()
    raise TypeError(f"expected camera JSON (a dict, path or bytes), got {type(camera).__name__}")


def camera_json(camera: CameraInput) -> Any:
    """Camera JSON as a value, for the JSON bodies."""
    if isinstance(camera, Mapping):
        return dict(camera)
    return json.loads(camera_text(camera))


def several(value: Any) -> list[Any]:
    """A list or tuple means several inputs (sketches, cameras); anything else is one."""
    return list(value) if isinstance(value, (list, tuple)) else [value]


def mesh_id(mesh: Mesh | str) -> str:
    return mesh.id if isinstance(mesh, Mesh) else mesh


def file_part(model: FileInput, default_name: str) -> Part:
    name, data = _read_file(model, default_name)
    return name, data, "application/octet-stream"
