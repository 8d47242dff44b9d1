"""The virtual-rig backend: the rig runtime's own command in a child process, stopped half-way."""

from __future__ import annotations

import time

import numpy as np
import pytest

from semiactive.app.runs import RecTail, RunManager, RunRecord, parse_request, rig_disturbance
from semiactive.base.errors import ConfigError

pytest.importorskip("semiactive.rig.runtime", reason="the rig runtime is not in this build")


def test_rig_disturbance():
    assert rig_disturbance({"road": "sine:amplitude=0.04,frequency=3"}) == "sine:frequency=3"
    assert rig_disturbance({"disturbance": "off", "road": "bump:height=1"}) == "off"
    with pytest.raises(ConfigError, match="^disturbance"):
        rig_disturbance({"road": "iso8608:class=C,speed=20"})


def test_panel_rig_is_the_default_of_rig_requests(tmp_path):
    from semiactive.app.runs import default_backends
    from semiactive.rig.config import PAPER_RIG_TOML

    rig = tmp_path / "lab.toml"
    rig.write_text(PAPER_RIG_TOML.replace('name = "paper-rig"', 'name = "lab"'))
    m = RunManager(tmp_path / "results", default_backends(str(rig)))
    be = m.backends["virtual-rig"]
    assert be.rig_of({}) == str(rig) and be.rig_of({"rig": "paper-rig"}) == "paper-rig"
    req = {"backend": "virtual-rig", "duration": 1, "out": "lab-run"}
    cfg, stem, backend = parse_request(req, m.results)  # what submit queues, not started here
    cmd = be.command(RunRecord("r1", req, cfg, stem, backend), tmp_path / "x.h5")
    assert cmd[cmd.index("--rig") + 1] == str(rig)
    bad = RunManager(tmp_path / "r2", default_backends(str(tmp_path / "missing.toml")))
    with pytest.raises(ConfigError, match="^rig: value"):
        bad.submit({"backend": "virtual-rig", "duration": 1})


def test_rec_tail_reads_whole_rows_incrementally(tmp_path):
    import json
    import struct

    from semiactive.rig.recording import MAGIC

    p = tmp_path / "x.rec"
    header = json.dumps({"columns": ["t", "a"]}).encode()
    tail = RecTail(p)
    assert tail.read() is None
    p.write_bytes(MAGIC + struct.pack("<I", len(header)) + header)
    assert tail.read().shape == (0, 2)
    rows = np.arange(6, dtype="<f8").reshape(3, 2)
    with open(p, "ab") as fh:
        fh.write(rows.tobytes()[:-4])  # a partial last row (a write in progress)
    np.testing.assert_array_equal(tail.read(), rows[:2])
    with open(p, "ab") as fh:
        fh.write(rows.tobytes()[-4:])
    np.testing.assert_array_equal(tail.read(), rows[2:])


def test_virtual_rig_run_stopped_half_way_is_safe(tmp_path):
    m = RunManager(tmp_path)
    with pytest.raises(ConfigError, match="^disturbance"):
        m.submit({"backend": "virtual-rig", "road": "bump:height=0.05,length=2,speed=10"})
    run = m.submit({"backend": "virtual-rig", "controller": "skyhook", "duration": 4,
                    "road": "sine:amplitude=0.04,frequency=2", "out": "rig/stop"})  # fmt: skip
    end = time.monotonic() + 240  # bounded: a cold numba cache compiles the rig kernels first
    while run.state in ("queued", "running") and time.monotonic() < end:
        if run.progress > 0.4:
            m.stop(run.id)
        time.sleep(0.05)
    assert run.state == "stopped", (run.state, run.message)
    assert "IDLE" in run.safety and "damper 0 V" in run.safety
    loop = run.metrics["loop"]
    assert loop["final_state"] == "IDLE"
    assert loop["transitions"] == ["IDLE-arm->ARMED", "ARMED-start->RUNNING",
                                   "RUNNING-stop->STOPPING", "STOPPING-done->IDLE"]  # fmt: skip
    assert 0.3 < run.progress < 0.9
    rows = run.telemetry.since(0)
    assert len(rows["t"]) > 50 and np.all(np.diff(rows["t"]) > 0)
    assert run.files[:2] == ["rig/stop.h5", "rig/stop.csv"]
    print("rig deadline misses:", loop["deadline_misses"], "of", loop["ticks"], "ticks")
