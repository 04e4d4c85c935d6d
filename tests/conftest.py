import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=2000, deadline=None)
settings.load_profile("ci")

GOLDEN = Path(__file__).parent / "golden"


@pytest.fixture
def golden():
    def load(name: str):
        return json.loads((GOLDEN / name).read_text())

    return load


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    return _free_port()


@pytest.fixture
def serve_in_thread():
    """``start(server, **uvicorn_config options) -> port``: the app on 127.0.0.1 in a thread, configured
    as ``fingerdrive serve`` runs it; every server started is stopped after the test."""
    import uvicorn

    from fingerdrive.server.app import uvicorn_config

    running = []

    def start(server, **options) -> int:
        port = _free_port()
        uv = uvicorn.Server(uvicorn_config(server, "127.0.0.1", port, **options))
        thread = threading.Thread(target=uv.run, daemon=True)
        thread.start()
        running.append((uv, thread))
        deadline = time.monotonic() + 10
        while not uv.started and time.monotonic() < deadline:
            time.sleep(0.02)
        return port

    yield start
    for uv, thread in running:
        uv.should_exit = True
        thread.join(timeout=10)


def _loop_pid(server_pid: int) -> int:
    for task in Path(f"/proc/{server_pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                return int(child)
    raise AssertionError(f"process {server_pid} has no loop process")


@pytest.fixture
def loop_pid():
    """``loop_pid(server_pid)``: the process a ``fingerdrive serve`` steps its world in."""
    return _loop_pid


def _gone(pid: int) -> bool:
    try:  # a zombie whose parent was killed counts as ended
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def _wait_gone(pid: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not _gone(pid):
        assert time.monotonic() < deadline, f"process {pid} still runs after {timeout_s} s"
        time.sleep(0.02)


@pytest.fixture
def wait_gone():
    """``wait_gone(pid, timeout_s)``: until process ``pid`` has ended."""
    return _wait_gone
