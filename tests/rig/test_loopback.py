"""The runtime against the virtual rig over loopback UDP (short runs, no timing asserts)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
from tests.rig.conftest import rig_toml

from semiactive.io.results import read_metadata, read_table
from semiactive.rig.backends import UdpBackend
from semiactive.rig.config import RigConfig
from semiactive.rig.recording import companion_path, read_recording, recover
from semiactive.rig.runtime import run_rig


def test_virtual_run_records_a_simulate_format_result(tmp_path):
    text = rig_toml(watchdog=0.2)
    cfg = RigConfig.from_toml_text(text)
    out = tmp_path / "run.h5"
    res = run_rig(cfg, UdpBackend(spawn=True, rig_toml=text), controller="constant:voltage=1.0",
                  disturbance="sine:frequency=2", duration=1.5, record=str(out), rig_text=text)  # fmt: skip
    loop = res.loop
    assert loop.ticks == 1500 and loop.final_state == "IDLE"
    assert loop.lost_packets == 0
    assert loop.transitions == ["IDLE-arm->ARMED", "ARMED-start->RUNNING",
                                "RUNNING-stop->STOPPING", "STOPPING-done->IDLE"]  # fmt: skip
    assert [e["reason"] for e in loop.safe_state_events] == ["stop"]
    t = read_table(out)
    for c in ("t", "road", "body_disp", "body_acc", "susp_travel", "tyre_defl", "voltage",
              "command", "valve", "ai0", "period_error_us", "seq"):  # fmt: skip
        assert c in t.columns
    assert np.all(np.isfinite(t["command"]))
    assert t["valve"].max() == 1 and t["road"].max() > 0.01  # the shaker moved the plate
    meta = read_metadata(out)
    assert meta["kind"] == "rig" and "rms_body_acc" in meta["metrics"]
    assert meta["metrics"]["loop"]["ticks"] == 1500
    assert "[shaker]" in meta["rig_toml"] and meta["versions"]["semiactive"]
    assert meta["calibration"]["body_acc"]["scale"] == 5.0
    # the companion stays and reads the same rows
    rec = read_recording(companion_path(out))
    assert len(rec["t"]) == 1500 and np.array_equal(rec["body_acc"], t["body_acc"], equal_nan=True)
    from semiactive.plotting import plot_result_file

    assert plot_result_file(out, tmp_path / "fig")


def test_fault_injection_every_fault_counted(tmp_path):
    text = rig_toml(watchdog=0.2)
    cfg = RigConfig.from_toml_text(text)
    be = UdpBackend(
        spawn=True, rig_toml=text, faults="drop=0.03,nan=0.02,stuck=body_acc@1.0,seed=2"
    )
    res = run_rig(cfg, be, controller="constant:voltage=1.0", disturbance="sine:frequency=2",
                  duration=1.6, rig_text=text)  # fmt: skip
    inj = next(e for e in be.events if e["event"] == "idle")["injected"]
    loop = res.loop
    assert inj["drop"] > 10 and inj["nan"] > 5 and inj["stuck"] > 300
    # a packet declared lost that arrives late is counted late instead (loaded machine)
    assert loop.lost_packets + loop.late_packets >= inj["drop"] >= loop.lost_packets
    assert inj["drop"] - loop.lost_packets <= loop.late_packets
    assert inj["nan"] - loop.late_packets - 2 <= loop.faults["nan"] <= inj["nan"]
    assert loop.faults["stuck"] >= inj["stuck"] - cfg.safety.stuck_ticks - loop.late_packets - 5
    assert loop.faults["lost"] >= loop.lost_packets - 2
    cmd = res.table["command"]
    assert np.all(np.isfinite(cmd)) and loop.nonfinite_commands_blocked == 0
    # a stuck body accelerometer: the controller never runs on it, the damper goes to 0
    assert res.table["voltage"][-100:].max() == 0.0


def test_kill9_of_the_runtime_rig_goes_safe_and_recording_survives(tmp_path, rig_process):
    rp = rig_process(rig_toml())
    toml = tmp_path / "rig.toml"
    toml.write_text(rig_toml())
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "semiactive", "rig", "run", "--rig", str(toml), "--backend",
           f"127.0.0.1:{rp.port}", "--controller", "constant:voltage=1.0", "--duration", "60",
           "--record", str(out)]  # fmt: skip
    runtime = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        rp.wait_event("reset", timeout=60)
        rec = companion_path(out)
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end and (not rec.exists() or rec.stat().st_size < 200_000):
            time.sleep(0.05)
        assert rec.exists(), runtime.stderr.read() if runtime.poll() is not None else "no file"
        os.kill(runtime.pid, signal.SIGKILL)
        runtime.wait(timeout=10)
        ev = rp.wait_event("safe_state", timeout=5)
    finally:
        if runtime.poll() is None:
            runtime.kill()
            runtime.wait(timeout=5)
        runtime.stderr.close()
    # Functional checks only (no timing asserts on a shared machine; `semiactive rig bench`
    # and docs/guide/rig.md report the measured figures): the rig's watchdog made it safe,
    # and the recording holds every tick the runtime answered but the last flush interval.
    assert ev["reason"] == "watchdog"
    assert ev["since_last_command_ms"] >= 20.0  # not before the watchdog time
    assert ev["damper_cmd"] == 0.0 and ev["valve"] == 0
    table = read_recording(companion_path(out))
    lost_ticks = ev["last_ack_seq"] - table["seq"][-1]
    assert len(table["t"]) > 400 and 0 <= lost_ticks <= 500, lost_ticks
    assert recover(companion_path(out), tmp_path / "recovered.h5").is_file()


def test_replay_backend_feeds_a_recording_back(tmp_path):
    text = rig_toml(watchdog=0.2)
    cfg = RigConfig.from_toml_text(text)
    out = tmp_path / "run.h5"
    run_rig(cfg, UdpBackend(spawn=True, rig_toml=text), controller="skyhook", duration=1.0,
            record=str(out), rig_text=text)  # fmt: skip
    from semiactive.rig.backends import ReplayBackend

    rep = run_rig(cfg, ReplayBackend(out), controller="skyhook", duration=1.0, rig_text=text)
    orig = read_table(out)
    # the same inputs through the same controller give the same commands (ticks whose
    # command missed the rig's tick aside, the inputs are identical)
    same = np.isclose(rep.table["voltage"], orig["voltage"], atol=1e-9)
    assert same.mean() > 0.99


def test_rig_and_simulate_agree_without_noise_and_delay(tmp_path):
    # Target: virtual rig without noise and delay vs simulate of the same configuration
    # (the recorded plate position as the road): RMS body acceleration within 2 %.
    from semiactive.rig.report import build_report, simulate_like

    text = rig_toml(actuation_delay=0, lag=0.0, watchdog=0.2)
    cfg = RigConfig.from_toml_text(text)
    out = tmp_path / "runs" / "agree.h5"
    res = run_rig(cfg, UdpBackend(spawn=True, rig_toml=text), controller="constant:voltage=0.8",
                  disturbance="sine:frequency=2", duration=3.0, settle=1.0, record=str(out),
                  rig_text=text)  # fmt: skip
    sim = simulate_like(res.table)
    t = res.table["t"]
    sel = t >= 1.0
    rig_rms = np.sqrt(np.mean(res.table["body_acc"][sel] ** 2))
    sim_rms = sim.metrics["rms_body_acc"]
    assert rig_rms > 0.5  # the shaker excites the car
    assert abs(rig_rms / sim_rms - 1) < 0.02, (rig_rms, sim_rms)
    paths = build_report(out.parent, tmp_path / "report")
    text9 = (tmp_path / "report" / "table9.md").read_text()
    assert "constant:voltage=0.8" in text9 and any(p.suffix == ".png" for p in paths)


def test_noisy_virtual_rig_with_the_kalman_estimator(tmp_path):
    # The sensing package's sensor model on the rig side and its Kalman filter in the runtime
    # (through semiactive.rig.sensing_adapter): the estimate follows the rig's true state.
    text = rig_toml(noise=True, watchdog=0.2)  # kalman: the default
    cfg = RigConfig.from_toml_text(text)
    res = run_rig(cfg, UdpBackend(spawn=True, rig_toml=text), controller="skyhook",
                  duration=2.5, settle=1.0, rig_text=text)  # fmt: skip
    t = res.table
    assert res.loop.final_state == "IDLE" and res.loop.faults["nan"] == 0
    sel = t["t"] >= 1.0
    true_v = t["true_body_vel"][sel]
    err = t["body_vel"][sel] - true_v
    assert np.sqrt(np.mean(err**2)) < 0.2 * np.sqrt(np.mean(true_v**2))
    assert res.table.metadata["sensing"]["estimator"] == "kalman"
    assert np.all(np.isfinite(t["command"]))
