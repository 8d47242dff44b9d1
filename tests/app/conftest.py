"""Fixtures of the panel tests: a browserless NiceGUI user, a live server on loopback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest
import pytest_asyncio

pytest.importorskip("nicegui", reason="the panel needs nicegui (pip install '.[panel]')")

from nicegui.testing.user import User  # noqa: E402
from nicegui.testing.user_simulation import user_simulation  # noqa: E402

MAIN = Path(__file__).with_name("panel_main.py")
REPO = Path(__file__).resolve().parents[2]


@pytest_asyncio.fixture
async def user(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> AsyncIterator[User]:
    """A simulated browser on the panel (no network, no browser)."""
    monkeypatch.setenv("SEMIACTIVE_PANEL_RESULTS", str(tmp_path / "results"))
    async with user_simulation(main_file=MAIN) as u:
        yield u


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LiveServer:
    """``semiactive panel`` in a child process on 127.0.0.1 (stopped by the fixture)."""

    def __init__(self, results: Path, token: str | None = None, host: str = "127.0.0.1") -> None:
        self.port = free_port()
        self.results = results
        self.token = token
        self.url = f"http://127.0.0.1:{self.port}"
        cmd = [sys.executable, "-m", "semiactive", "panel", "--host", host, "--port",
               str(self.port), "--results", str(results)] + (["--token", token] if token else [])  # fmt: skip
        env = {**os.environ, "MPLBACKEND": "Agg"}
        self.log = results.parent / f"panel-{self.port}.log"
        self.proc = subprocess.Popen(cmd, stdout=open(self.log, "wb"), stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env, cwd=REPO)  # fmt: skip
        self._wait()

    def _wait(self, timeout: float = 60.0) -> None:
        import httpx

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError("panel exited: " + self.log.read_text())
            try:
                httpx.get(self.url + "/api/runs", timeout=1.0,
                          headers=self.headers())  # fmt: skip
                return
            except httpx.HTTPError:
                time.sleep(0.2)
        raise RuntimeError("panel did not start: " + self.log.read_text())

    def headers(self) -> dict[str, str]:
        """Authorization header when the server has a token."""
        return {"Authorization": f"Bearer {self.token}"} if self.token else {}

    def close(self) -> None:
        """Stop the child process (our own, by its handle)."""
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A panel served on loopback for this module's tests."""
    s = LiveServer(tmp_path_factory.mktemp("panel") / "results")
    yield s
    s.close()
