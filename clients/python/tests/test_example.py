"""`examples/eight_views.py` as a user runs it: a process of its own, in an empty folder,
against the test server; it must leave eight PNG views there."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from conftest import EXAMPLES, REPO, Server
from PIL import Image

SCRIPT = REPO / "clients" / "python" / "examples" / "eight_views.py"


def test_the_example_writes_eight_views(server: Server, tmp_path: Path) -> None:
    env = {**os.environ, "HP_URL": server.url, "HP_EXAMPLES": str(EXAMPLES)}
    env.pop("HP_API_TOKEN", None)
    run = subprocess.run(
        [sys.executable, str(SCRIPT)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    lines = run.stdout.splitlines()
    assert any(line.startswith("progress") and "running" in line for line in lines), lines
    assert any(line.startswith("end") and "succeeded" in line for line in lines), lines
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == [f"view-{azimuth:03d}.png" for azimuth in range(0, 360, 45)]
    pictures = [Image.open(tmp_path / name) for name in names]
    assert all(p.format == "PNG" and p.size == (1024, 768) for p in pictures)
    # Eight different views, not one drawn eight times.
    assert len({p.tobytes() for p in pictures}) == 8
