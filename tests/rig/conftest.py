"""Helpers of the rig tests: loopback only, bounded waits, every process killed."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import pytest

from semiactive.rig.config import PAPER_RIG_TOML


def rig_toml(**virtual) -> str:
    """The paper-rig TOML with ``[virtual]`` settings and an optional driver lag override."""
    text = PAPER_RIG_TOML
    lag = virtual.pop("lag", None)
    watchdog = virtual.pop("watchdog", None)
    if watchdog is not None:  # the shared test machine stalls processes for tens of ms
        text = text.replace("watchdog = 0.02 ", f"watchdog = {watchdog} ")
    if lag is not None:
        text = text.replace("lag = 0.003", f"lag = {lag}")
    for k, v in virtual.items():
        old = {"actuation_delay": "actuation_delay = 1", "noise": "noise = false"}[k]
        text = text.replace(old, f"{k} = {str(v).lower()}")
    return text


class RigProcess:
    """``semiactive rig virtual`` in a subprocess; JSON events collected on a thread."""

    def __init__(self, toml_path, faults: str = "", realtime: bool = False) -> None:
        cmd = [sys.executable, "-m", "semiactive", "rig", "virtual", "--rig", str(toml_path),
               "--port", "0", "--once", "--idle-timeout", "60"]  # fmt: skip
        if faults:
            cmd += ["--faults", faults]
        if realtime:
            cmd.append("--realtime")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, bufsize=1)
        self.events: list[dict] = []
        first = self.proc.stdout.readline()
        self.events.append(json.loads(first))
        self.port = int(self.events[0]["port"])
        self.thread = threading.Thread(target=self._collect, daemon=True)
        self.thread.start()

    def _collect(self) -> None:
        for line in self.proc.stdout:
            self.events.append(json.loads(line))

    def wait_event(self, name: str, timeout: float = 10.0) -> dict:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            for e in self.events:
                if e["event"] == name:
                    return e
            time.sleep(0.01)
        raise AssertionError(f"no {name!r} event within {timeout} s: {self.events}")

    def close(self) -> None:
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=5)
        self.thread.join(timeout=2)
        self.proc.stdout.close()


@pytest.fixture
def rig_process(tmp_path):
    """Factory of virtual-rig processes, all killed at the end of the test."""
    procs: list[RigProcess] = []

    def start(toml_text: str = PAPER_RIG_TOML, faults: str = "") -> RigProcess:
        p = tmp_path / f"rig{len(procs)}.toml"
        p.write_text(toml_text)
        rp = RigProcess(p, faults)
        procs.append(rp)
        return rp

    yield start
    for rp in procs:
        if rp.proc.poll() is None:
            rp.proc.kill()
        rp.close()
