"""Helpers of the panel tests: a live ``semiactive panel`` on loopback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LiveServer:
    """``semiactive panel`` in a child process on 127.0.0.1 (stopped by the fixture)."""

    def __init__(
        self, results: Path, token: str | None = None, host: str = "127.0.0.1",
        rig: str | None = None,
    ) -> None:  # fmt: skip
        self.port = free_port()
        self.results = results
        self.token = token
        self.url = f"http://127.0.0.1:{self.port}"
        cmd = [sys.executable, "-m", "semiactive", "panel", "--host", host, "--port",
               str(self.port), "--results", str(results)] + (["--token", token] if token else [])  # fmt: skip
        cmd += ["--rig", rig] if rig else []
        # Not PYTEST_CURRENT_TEST: NiceGUI would take the child for its own screen test.
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST")}
        env["MPLBACKEND"] = "Agg"
        self.log = results.parent / f"panel-{self.port}.log"
        self._log_file = open(self.log, "wb")  # noqa: SIM115 (closed in close())
        self.proc = subprocess.Popen(cmd, stdout=self._log_file, stderr=subprocess.STDOUT,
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
            self.proc.wait(10)
        self._log_file.close()
