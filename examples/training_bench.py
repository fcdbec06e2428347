"""The eager-PyTorch reference for `examples/training_bench.rs`.

What a researcher's notebook would write for the project's training: the same MLP
(3 -> 128 x 3 -> 15, SiLU, last layer zero, the shift entries' gain), the same five losses
(paper eqs. 6-12 as `src/learning/losses.rs` computes them), the same sampled smoothness
and depth pairs, Adam with the same cosine learning rate, on the batches the Rust bench
exported (a safetensors file per batch, its term counts in the manifest), iteration `i` of a stage on batch
`i % batches`. Only the optimisation is timed: no contours, matching or metrics.

Run by the bench with the project's torch venv: `python3 examples/training_bench.py
MANIFEST.json`; prints one JSON object (seconds per schedule and stage) on stdout.
"""

import json
import math
import struct
import sys
import time

import torch

DTYPES = {"F32": torch.float32, "I64": torch.int64}


def read_safetensors(path):
    """The tensors of a safetensors file (an 8-byte header length, a JSON header, then the
    raw little-endian data) and its metadata."""
    with open(path, "rb") as f:
        data = f.read()
    (header_len,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + header_len])
    body = memoryview(data)[8 + header_len :]
    tensors = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        start, end = info["data_offsets"]
        dtype = DTYPES[info["dtype"]]
        if end > start:
            t = torch.frombuffer(bytearray(body[start:end]), dtype=dtype)
        else:
            t = torch.zeros(0, dtype=dtype)
        tensors[name] = t.reshape(info["shape"])
    return tensors, header.get("__metadata__", {})


class Mlp(torch.nn.Module):
    def __init__(self, width, layers, gain):
        super().__init__()
        dims = [3] + [width] * layers
        self.hidden = torch.nn.ModuleList(
            torch.nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:])
        )
        self.out = torch.nn.Linear(dims[-1], 15)
        torch.nn.init.zeros_(self.out.weight)
        torch.nn.init.zeros_(self.out.bias)
        g = torch.ones(15)
        g[[2, 3, 6, 7]] = gain
        self.register_buffer("gain", g.view(1, 15))

    def matrices(self, x):
        for layer in self.hidden:
            x = torch.nn.functional.silu(layer(x))
        delta = self.out(x) * self.gain
        delta = torch.cat([delta, torch.zeros(delta.shape[0], 1)], 1).view(-1, 4, 4)
        return delta + torch.eye(4)


def project(d, clip, size_px):
    y = torch.bmm(d, clip.unsqueeze(-1)).squeeze(-1)
    ndc = y[:, :3] / y[:, 3:4]
    x_px = (ndc[:, 0] + 1.0) * 0.5 * size_px[:, 0]
    y_px = (1.0 - ndc[:, 1]) * 0.5 * size_px[:, 1]
    return torch.stack([x_px, y_px], 1), ndc[:, 2]


def losses(model, b, m, optim, weights, gen):
    d = model.matrices(b["points"])
    px, depth = project(d, b["clip"], b["size_px"])
    dev = px / b["diag"]
    data = (
        (dev - b["target"]).abs().sum(1) * b["alpha"]
    ).sum() / (float(m["matched"]) * float(m["analytic_distance"]))
    pj, pi, pk = dev[b["triplets.j"]], dev[b["triplets.i"]], dev[b["triplets.k"]]
    a = pj - pi
    cos, sin = b["triplets.cos"], b["triplets.sin"]
    rotated = torch.stack(
        [cos * a[:, 0] - sin * a[:, 1], sin * a[:, 0] + cos * a[:, 1]], 1
    ) * b["triplets.ratio"].unsqueeze(1)
    shape = ((pk - pi - rotated).pow(2).sum(1) * b["triplets.weight"]).sum() / float(
        m["triplets"]
    )
    edge = dev[b["edges.b"]] - dev[b["edges.a"]]
    slope = (
        ((edge * b["edges.normal"]).sum(1) / b["edges.length"]).pow(2)
        * b["edges.weight"]
    ).sum() / float(m["edges"])
    n = b["points"].shape[0]
    half = max(optim["smoothness_pairs"] // 2, 1)
    sigma = optim["smoothness_sigma"]
    on_curves = b["points"][torch.randint(0, n, (half,), generator=gen)]
    in_box = torch.rand(half, 3, generator=gen) * 2.0 - 1.0
    anchor = torch.cat([on_curves, in_box], 0)
    partner = anchor + torch.randn(2 * half, 3, generator=gen) * sigma
    both = model.matrices(torch.cat([anchor, partner], 0))
    weight = torch.exp((anchor - partner).pow(2).sum(1) / (-2.0 * sigma * sigma))
    frob = ((both[: 2 * half] - both[2 * half :]).pow(2).sum((1, 2)) + 1e-12).sqrt()
    smooth = (weight * frob).mean()
    pairs = max(optim["depth_pairs"], 1)
    ia = torch.randint(0, n, (pairs,), generator=gen)
    ib = torch.randint(0, n, (pairs,), generator=gen)
    ana = b["analytic_depth"]
    depth_term = ((depth[ia] - depth[ib]) - (ana[ia] - ana[ib])).abs().mean()
    total = (
        data * weights["data"]
        + shape * weights["shape"]
        + slope * weights["slope"]
        + smooth * weights["smoothness"]
        + depth_term * weights["depth"]
    )
    return total


def run_schedule(schedule, mlp, weights, seed):
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = Mlp(mlp["width"], mlp["hidden_layers"], mlp["translation_gain"])
    stages = []
    for stage in schedule["stages"]:
        batches = [(read_safetensors(b["file"])[0], b["counts"]) for b in stage["batches"]]
        optim = stage["optim"]
        opt = torch.optim.Adam(model.parameters(), lr=optim["learning_rate"])
        started = time.perf_counter()
        iterations = optim["iterations"]
        for it in range(iterations):
            t = it / max(iterations, 1)
            f = optim["final_lr_factor"]
            lr = optim["learning_rate"] * (f + (1 - f) * 0.5 * (1 + math.cos(math.pi * t)))
            for group in opt.param_groups:
                group["lr"] = lr
            b, m = batches[it % len(batches)]
            total = losses(model, b, m, optim, weights, gen)
            opt.zero_grad()
            total.backward()
            opt.step()
            if not math.isfinite(total.item()):
                raise SystemExit(f"{stage['name']}: the loss diverged at iteration {it}")
        stages.append({"name": stage["name"], "seconds": time.perf_counter() - started})
    return {"stages": stages, "seconds": sum(s["seconds"] for s in stages)}


def main():
    with open(sys.argv[1]) as f:
        manifest = json.load(f)
    torch.set_num_threads(manifest["threads"])
    out = {"torch": torch.__version__, "threads": torch.get_num_threads(), "schedules": {}}
    for name, schedule in manifest["schedules"].items():
        out["schedules"][name] = run_schedule(
            schedule, manifest["mlp"], manifest["weights"], manifest["seed"]
        )
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    main()
