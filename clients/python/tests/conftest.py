"""The real server the tests talk to: `human-perspective serve` on a free loopback port with a
scratch data directory, started once for the session (as `tests/service/common` starts it
for the Rust suites), and a second one with an API token for the auth tests. `HP_BINARY`
names the binary (default: the checkout's release build). A failed test shows the servers'
logs."""

from __future__ import annotations

import os
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from human_perspective import Client, Mesh, ModelHandle, TrainingEvent, TrainingJobHandle

REPO = Path(__file__).resolve().parents[3]
EXAMPLES = REPO / "examples"
# Trains in a second or two on the example scene: the tests need a model, not a good one.
QUICK = {"initial": {"iterations": 40}, "augmentation": {"enabled": False}}
# Runs long enough to be cancelled while it trains.
LONG = {"initial": {"iterations": 3000}, "augmentation": {"enabled": False}}
TOKEN = "python-client-test-token"


@dataclass
class Server:
    process: subprocess.Popen[bytes]
    url: str
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=15)


_started: list[Server] = []


def binary() -> Path:
    path = Path(os.environ.get("HP_BINARY", REPO / "target" / "release" / "human-perspective"))
    if not path.is_file():
        pytest.fail(f"no server binary at {path}: cargo build --release, or set HP_BINARY")
    return path


def start_server(data_dir: Path, *extra: str) -> Server:
    data_dir.mkdir(parents=True, exist_ok=True)
    log_path = data_dir / "server.log"
    # The server reads its flags from HP_* variables too: none of the caller's may leak in.
    env = {k: v for k, v in os.environ.items() if not k.startswith("HP_")}
    command = [str(binary()), "serve", "--listen", "127.0.0.1:0", "--data-dir", str(data_dir)]
    with open(log_path, "ab") as log:
        process = subprocess.Popen(
            [*command, *extra], stdout=subprocess.PIPE, stderr=log, env=env
        )
    assert process.stdout is not None
    stdout = process.stdout
    first: list[bytes] = []
    reader = threading.Thread(target=lambda: first.append(stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout=60)
    line = first[0].decode() if first else ""
    if "listening on http://" not in line:
        process.kill()
        process.wait()
        pytest.fail(f"the server did not start (printed {line!r}); log:\n{log_path.read_text()}")
    address = line.split("listening on http://", 1)[1].split()[0]
    # Keep draining stdout so the server never blocks on a full pipe.
    threading.Thread(target=lambda: stdout.read(), daemon=True).start()
    server = Server(process, f"http://{address}", log_path)
    _started.append(server)
    return server


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    started = start_server(tmp_path_factory.mktemp("server"))
    yield started
    started.stop()


@pytest.fixture(scope="session")
def token_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """With an API token, no training worker (`--role api`: its jobs stay queued) and a
    queue of one job: a second job is a `429`."""
    started = start_server(
        tmp_path_factory.mktemp("token-server"),
        *("--api-token", TOKEN, "--role", "api", "--max-queued-jobs", "1"),
    )
    yield started
    started.stop()


@pytest.fixture
def client(server: Server) -> Iterator[Client]:
    with Client(server.url) as hp:
        yield hp


@dataclass
class Trained:
    mesh: Mesh
    job: TrainingJobHandle
    events: list[TrainingEvent]
    model: ModelHandle


@pytest.fixture(scope="session")
def trained(server: Server) -> Iterator[Trained]:
    """One quick model of the example scene, trained while following its events."""
    with Client(server.url) as hp:
        mesh = hp.upload_mesh(EXAMPLES / "scene.obj")
        job = hp.train(mesh, EXAMPLES / "sketch.svg", EXAMPLES / "camera.json", config=QUICK)
        events = list(job.events())
        yield Trained(mesh, job, events, job.model())


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[Any]) -> Any:
    report = yield
    if report.failed:
        for server in _started:
            tail = "\n".join(server.log().splitlines()[-40:])
            report.sections.append((f"server log ({server.url}, last 40 lines)", tail))
    return report
