"""``semiactive rig`` commands: init, one-line errors, Ctrl-C stops safely."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
from tests.rig.conftest import rig_toml
from typer.testing import CliRunner

from semiactive.cli.main import app
from semiactive.io.results import read_table
from semiactive.rig.config import PAPER_RIG_TOML, RigConfig

runner = CliRunner()


def test_init_writes_the_example_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "rig.toml"
    r = runner.invoke(app, ["rig", "init", str(out)])
    assert r.exit_code == 0 and out.read_text() == PAPER_RIG_TOML
    assert RigConfig.load(out).name == "paper-rig"
    r = runner.invoke(app, ["rig", "init", str(out)])
    assert r.exit_code == 2 and "error: out:" in r.output


def test_bad_rig_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_RIG_TOML.replace("loop_rate = 1000.0", "loop_rate = 0.0"))
    r = runner.invoke(app, ["rig", "run", "--rig", str(bad), "--backend", "virtual"])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: rig.loop_rate")


def test_bad_backend_and_faults_without_virtual(tmp_path):
    r = runner.invoke(app, ["rig", "run", "--backend", "somewhere"])
    assert r.exit_code == 2 and "error: backend" in r.output
    r = runner.invoke(app, ["rig", "run", "--backend", "127.0.0.1:9", "--faults", "drop=0.1"])
    assert r.exit_code == 2 and "error: faults" in r.output
    r = runner.invoke(app, ["rig", "virtual", "--faults", "drop=2"])
    assert r.exit_code == 2 and "error: faults.drop" in r.output


def test_ctrl_c_stops_safely_and_writes_the_record(tmp_path, rig_process):
    rp = rig_process(rig_toml(watchdog=0.2))
    toml = tmp_path / "rig.toml"
    toml.write_text(rig_toml(watchdog=0.2))
    out = tmp_path / "stopped.h5"
    cmd = [sys.executable, "-m", "semiactive", "rig", "run", "--rig", str(toml), "--backend",
           f"127.0.0.1:{rp.port}", "--controller", "skyhook", "--duration", "60",
           "--record", str(out), "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        rp.wait_event("reset", timeout=60)
        time.sleep(1.5)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
    assert proc.returncode == 0, stderr
    ev = rp.wait_event("safe_state", timeout=5)
    assert ev["reason"] == "stop"  # the runtime stopped the rig, not its watchdog
    m = json.loads(stdout.strip().splitlines()[-1])
    assert m["loop"]["final_state"] == "IDLE"
    assert "RUNNING-stop->STOPPING" in m["loop"]["transitions"]
    t = read_table(out)
    assert 0.5 < t["t"][-1] < 30 and np.isfinite(t["command"]).all()
