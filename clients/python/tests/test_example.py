"""`examples/eight_views.py` as a user runs it: a process of its own, in an empty folder,
against the test server; it must leave eight PNG views there. And the READMEs' Python
blocks, run as pasted."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import EXAMPLES, REPO, Server
from PIL import Image

SCRIPT = REPO / "clients" / "python" / "examples" / "eight_views.py"


def run_script(script: Path, cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    """`python3 script` in `cwd` as a user runs it (no token: the test server has none), with
    `env` added; it must succeed."""
    environment = {k: v for k, v in os.environ.items() if k != "HP_API_TOKEN"} | env
    run = subprocess.run(
        [sys.executable, str(script)],
        cwd=cwd,
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    return run


def test_the_example_writes_eight_views(server: Server, tmp_path: Path) -> None:
    run = run_script(SCRIPT, tmp_path, HP_URL=server.url, HP_EXAMPLES=str(EXAMPLES))
    lines = run.stdout.splitlines()
    assert any(line.startswith("progress") and "running" in line for line in lines), lines
    assert any(line.startswith("end") and "succeeded" in line for line in lines), lines
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == [f"view-{azimuth:03d}.png" for azimuth in range(0, 360, 45)]
    pictures = [Image.open(tmp_path / name) for name in names]
    assert all(p.format == "PNG" and p.size == (1024, 768) for p in pictures)
    # Eight different views, not one drawn eight times.
    assert len({p.tobytes() for p in pictures}) == 8


def python_blocks(markdown: str) -> list[str]:
    """The ```python blocks of a Markdown text, in order."""
    blocks: list[str] = []
    current: list[str] | None = None
    for line in markdown.splitlines():
        fence = line.strip().startswith("```")
        if current is None and fence and line.strip() == "```python":
            current = []
        elif current is not None and fence:
            blocks.append("\n".join(current) + "\n")
            current = None
        elif current is not None:
            current.append(line)
    return blocks


@pytest.mark.parametrize(
    "readme, index",
    [("README.md", 0), ("clients/python/README.md", 0), ("clients/python/README.md", 1)],
)
def test_the_readmes_python_runs_verbatim(
    server: Server, tmp_path: Path, readme: str, index: int
) -> None:
    """The READMEs' ```python blocks (the top-level one's dozen lines, the client's quick
    start and its async example) as a user pastes them (only the URL is the test server's),
    run from a folder laid out like the repository's root."""
    blocks = python_blocks((REPO / readme).read_text())
    assert len(blocks) == (1 if readme == "README.md" else 2), f"{readme}'s Python blocks"
    block = blocks[index]
    assert '"http://127.0.0.1:8080"' in block
    (tmp_path / "examples").symlink_to(EXAMPLES)
    script = tmp_path / "readme.py"
    script.write_text(block.replace('"http://127.0.0.1:8080"', repr(server.url)))
    run = run_script(script, tmp_path)
    if "view-" in block:
        names = sorted(p.name for p in tmp_path.glob("view-*.png"))
        assert names == [f"view-{azimuth:03d}.png" for azimuth in range(0, 360, 45)]
        assert "succeeded" in run.stdout, run.stdout
    else:
        assert run.stdout.strip().splitlines()[-1] == "1.0", run.stdout
