#!/usr/bin/env python3
"""Writes the generated fuzz inputs: the `.hpm` seeds (fuzz/seeds/hpm/) and issue 11's table
inputs (tests/fuzz-regressions/), so each committed file can be rebuilt and read as a recipe.
Run from anywhere: `python3 fuzz/make_inputs.py`. Hand-written seeds are plain files."""
import json
import struct
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SEEDS = ROOT / "fuzz" / "seeds"
REGRESSIONS = ROOT / "tests" / "fuzz-regressions"

CUBE_CAMERA = {
    "image": {"width": 512, "height": 512},
    "view": {"eye": [2, 1.5, 2.5], "target": [0, 0, 0], "up": [0, 1, 0]},
    "projection": {"type": "perspective", "fov_y_deg": 40, "near": 0.01, "far": 100},
}


def safetensors(tensors):
    """tensors: list of (name, shape, values) in f32 → safetensors bytes."""
    header, blob = {}, b""
    for name, shape, values in tensors:
        data = struct.pack(f"<{len(values)}f", *values)
        header[name] = {"dtype": "F32", "shape": shape, "data_offsets": [len(blob), len(blob) + len(data)]}
        blob += data
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + blob


def mlp_tensors(width, hidden_layers, inputs=3, outputs=15):
    tensors, n_in = [], inputs
    for layer in range(hidden_layers):
        tensors.append((f"hidden{layer}.weight", [width, n_in], [0.01 * (i % 7) for i in range(width * n_in)]))
        tensors.append((f"hidden{layer}.bias", [width], [0.0] * width))
        n_in = width
    tensors.append(("out.weight", [outputs, n_in], [0.0] * (outputs * n_in)))
    tensors.append(("out.bias", [outputs], [0.0] * outputs))
    return tensors


def hpm(metadata, weights, mesh=b""):
    meta = json.dumps(metadata).encode()
    out = b"HPM1\n" + struct.pack("<Q", len(meta)) + meta
    out += struct.pack("<Q", len(weights)) + weights
    return out + struct.pack("<Q", len(mesh)) + mesh


def metadata(width, hidden_layers, kind="deviation3d"):
    return {
        "format_version": 2,
        "crate_version": "0.1.0",
        "mlp": {"kind": kind, "hidden_layers": hidden_layers, "width": width, "translation_gain": 1.0},
        "normalization": {"center": [0.0, 0.0, 0.0], "half_extent": 0.5},
        "training_camera": CUBE_CAMERA,
        "mesh_id": "0" * 64,
        "config": {},
        "metrics": {},
    }


def main():
    cube = (SEEDS / "obj" / "cube.obj").read_bytes()
    (SEEDS / "hpm" / "cube_width4.hpm").write_bytes(
        hpm(metadata(4, 1), safetensors(mlp_tensors(4, 1)), cube))
    (SEEDS / "hpm" / "no_mesh_offset2d.hpm").write_bytes(
        hpm(metadata(3, 2, "offset2d"), safetensors(mlp_tensors(3, 2, inputs=2, outputs=2))))

    # Issue 11's table, the rows that are parser inputs.
    obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\n" + "f 1 2 3\n" * 30_000
    (REGRESSIONS / "obj" / "issue11-30000-duplicate-faces.obj").write_text(obj)
    path = "M 0 0" + " c 1e6 1e6 -1e6 -1e6 1 1" * 5_000
    svg = f'<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512"><path d="{path}" fill="none" stroke="black"/></svg>\n'
    (REGRESSIONS / "sketch_svg" / "issue11-cubic-1e6-120kb.svg").write_text(svg)
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">'
           '<path d="M 0 0 Q 9e6 9e6 0 0 T 1 1 T 2 2" fill="none" stroke="black"/></svg>\n')
    (REGRESSIONS / "sketch_svg" / "issue11-quadratic-9e6.svg").write_text(svg)
    # An empty safetensors block: the architecture is what allocates.
    (REGRESSIONS / "hpm" / "issue11-width4096-16-layers.hpm").write_bytes(
        hpm(metadata(4096, 16), safetensors([])))
    camera = json.loads(json.dumps(CUBE_CAMERA))
    camera["projection"]["fov_y_deg"] = 0.0001
    (REGRESSIONS / "camera_json" / "issue11-fov-0.0001deg.json").write_text(json.dumps(camera) + "\n")


if __name__ == "__main__":
    main()
