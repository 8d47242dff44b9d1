"""How a run ends: the stop sequence, ESTOP, faults and their exit codes (issue 24)."""

from __future__ import annotations

import numpy as np
import pytest
from tests.rig.fake_rig import CFG, ScriptedRig

from semiactive.rig import protocol as W
from semiactive.rig import runtime as R


def _run(be, duration=0.6, **kw):
    return R.run_rig(CFG, be, controller="constant:voltage=1.0", disturbance="sine:frequency=2",
                     duration=duration, **kw)  # fmt: skip


def _stop_flags(be):
    return [
        f & (W.CMD_STOP | W.CMD_ESTOP) for _, _, f, _ in be.writes if f & (W.CMD_STOP | W.CMD_ESTOP)
    ]


def test_a_second_ctrl_c_during_the_stop_sequence_sends_estop():
    be = ScriptedRig(confirm_safe=False, sigint_at=30, sigint_on_stop=True)
    res = _run(be)
    flags = _stop_flags(be)
    assert flags[0] == W.CMD_STOP  # the first Ctrl-C: a controlled stop
    assert W.CMD_ESTOP in flags  # the second, during the STOP packets: ESTOP from then on
    i = flags.index(W.CMD_ESTOP)
    assert all(f == W.CMD_ESTOP for f in flags[i:]) and len(flags) <= R.STOP_PACKETS + 1
    assert all(c == CFG.driver.command_min and v == 0 for c, v, f, _ in be.writes[-len(flags) :])
    assert res.loop.final_state == "ESTOP" and res.loop.exit_code == 9
    assert "RUNNING-stop->STOPPING" in res.loop.transitions
    assert "STOPPING-estop->ESTOP" in res.loop.transitions
    assert res.loop.ticks == 31


def test_an_endpoint_that_never_confirms_safe_is_a_fault_with_a_warning():
    be = ScriptedRig(confirm_safe=False)
    res = _run(be, duration=0.2)
    flags = _stop_flags(be)
    assert flags == [W.CMD_STOP] * R.STOP_PACKETS  # every retry sent, then given up
    loop = res.loop
    assert loop.final_state == "FAULT" and loop.fault_reason == "safe_unconfirmed"
    assert not loop.safe_confirmed and loop.exit_code == 8
    assert any("did not confirm SAFE" in w for w in loop.warnings)
    assert res.metrics["loop"]["exit_code"] == 8 and res.metrics["loop"]["outcome"] == (
        "safe_unconfirmed"
    )


def test_a_confirmed_stop_is_ok():
    res = _run(ScriptedRig(), duration=0.2)
    loop = res.loop
    assert (loop.final_state, loop.safe_confirmed, loop.exit_code, loop.warnings) == (
        "IDLE", True, 0, [])  # fmt: skip


@pytest.mark.parametrize("kw, reason, code, t_fault", [
    (dict(safe_at=100), "rig_safe", 4, 0.1),
    (dict(nan_from=100), "faulty_ticks", 5, 0.1 + (CFG.safety.fault_ticks - 1) * CFG.period),
    (dict(big_acc_at=100), "safety_limit", 6, 0.1),
    (dict(jump_at=(100, 5000)), "sequence_jump", 7, 0.099),
    (dict(silent_from=100), "rig_silent", 3, 0.1),
])  # fmt: skip
def test_every_fault_has_its_exit_code_and_reason(kw, reason, code, t_fault):
    be = ScriptedRig(**kw)
    res = _run(be, duration=1.0)
    loop = res.loop
    assert loop.final_state == "FAULT", loop.transitions
    assert (loop.fault_reason, loop.exit_code) == (reason, code)
    assert loop.fault_t == pytest.approx(t_fault, abs=1.5e-3)
    assert R.EXIT_CODES[reason][0] == code and R.EXIT_CODES[reason][1].startswith("FAULT")
    # safe outputs with STOP from the fault on, and the fault tick recorded as FAULT
    i = next(i for i, w in enumerate(be.writes) if w[2] & W.CMD_STOP)
    assert i >= 90 and all(f & W.CMD_STOP and c == CFG.driver.command_min and v == 0
                           for c, v, f, _ in be.writes[i:])  # fmt: skip
    state = res.table["state"]  # (no tick row follows a jump or a silence)
    assert np.all(state[:90] == R.State.RUNNING)
    assert state[-1] == (R.State.RUNNING if reason in ("sequence_jump", "rig_silent") else
                         R.State.FAULT)  # fmt: skip


def test_exit_codes_are_distinct_and_documented():
    from pathlib import Path

    codes = [c for c, _ in R.EXIT_CODES.values()]
    assert len(set(codes)) == len(codes) and 1 not in codes and 2 not in codes
    doc = (Path(__file__).parents[2] / "docs" / "guide" / "rig.md").read_text()
    for key, (code, _) in R.EXIT_CODES.items():
        assert f"| {code} | `{key}` |" in doc, key


@pytest.mark.parametrize("as_json", [False, True])
def test_cli_exit_code_and_reason_without_json_too(monkeypatch, as_json):
    import json

    from typer.testing import CliRunner

    from semiactive.cli.main import app
    from semiactive.rig import backends

    monkeypatch.setattr(backends, "make_backend", lambda *a, **k: ScriptedRig(safe_at=100))
    args = ["rig", "run", "--controller", "constant:voltage=1.0", "--duration", "0.5"]
    r = CliRunner().invoke(app, args + (["--json"] if as_json else []))
    assert r.exit_code == 4, r.output
    assert "rig run: FAULT (rig_safe) at t = 0.100 s: FAULT: the rig went SAFE by itself" in (
        r.stderr
    )
    if as_json:
        loop = json.loads(r.stdout.strip().splitlines()[-1])["loop"]
        assert (loop["outcome"], loop["exit_code"], loop["fault_reason"]) == ("rig_safe", 4,
                                                                              "rig_safe")  # fmt: skip
    else:
        assert "rig_safe" in r.stdout and "FAULT" in r.stdout


def test_cli_warns_when_safe_is_never_confirmed(monkeypatch):
    from typer.testing import CliRunner

    from semiactive.cli.main import app
    from semiactive.rig import backends

    monkeypatch.setattr(backends, "make_backend", lambda *a, **k: ScriptedRig(confirm_safe=False))
    r = CliRunner().invoke(app, ["rig", "run", "--duration", "0.2"])
    assert r.exit_code == 8
    assert "warning: the rig did not confirm SAFE after 50 STOP packets" in r.stderr


@pytest.mark.parametrize("estimator, controller", [("ideal", "fuzzy-de-pid"),
                                                   ("kalman", "skyhook")])  # fmt: skip
def test_nothing_compiles_after_the_reset(estimator, controller):
    # The kernels are compiled (or loaded from the cache) before the backend's RESET: once
    # the rig's clock and watchdog run, no tick waits for numba.  Every compiled function
    # the loop calls is reached through these two dispatchers.
    from semiactive.rig.config import PAPER_RIG_TOML, RigConfig

    cfg = RigConfig.from_toml_text(
        PAPER_RIG_TOML.replace('kind = "kalman"', f'kind = "{estimator}"')
    )
    seen = {}

    class Probe(ScriptedRig):
        def start(self, period):
            seen["start"] = (len(R.control_compute.signatures), len(R.safe_output.signatures))
            super().start(period)

        def close(self):
            seen["close"] = (len(R.control_compute.signatures), len(R.safe_output.signatures))

    R.run_rig(cfg, Probe(nan_from=50), controller=controller, duration=0.2)
    assert seen["start"] == seen["close"] and min(seen["start"]) >= 1
