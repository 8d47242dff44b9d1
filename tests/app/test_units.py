"""Panel building blocks without a server: paths, uploads, options, requests, telemetry, token."""

from __future__ import annotations

import asyncio
import os

import numpy as np
import pytest

from semiactive.app.options import controller_options, controller_spec, road_spec
from semiactive.app.paths import MAX_UPLOAD_BYTES, output_stem, save_upload
from semiactive.app.runs import RunManager, decimate, json_safe, parse_request
from semiactive.app.security import TokenMiddleware, choose_token, is_loopback
from semiactive.base.errors import ConfigError, SpecError
from semiactive.control.registry import CONTROLLERS, parse_controller
from semiactive.simulation import SimulationConfig, run


@pytest.mark.parametrize("name", ["run1", "a/b", "x.h5", "sweep-1/r_2.csv"])
def test_output_inside(tmp_path, name):
    stem = output_stem(tmp_path, name)
    assert stem.parent.resolve().is_relative_to(tmp_path.resolve())
    assert stem.suffix == ""


@pytest.mark.parametrize("name", ["", "..", "../x", "a/../../x", "/abs", "a\\b", "a//b", ".hidden",
                                  "a b", "~/x", "a/b/c/d"])  # fmt: skip
def test_output_refused(tmp_path, name):
    with pytest.raises(ConfigError, match="^out: "):
        output_stem(tmp_path, name)


def test_output_symlink_out_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    res = tmp_path / "res"
    res.mkdir()
    os.symlink(outside, res / "link")
    with pytest.raises(ConfigError, match="symlink"):
        output_stem(res, "link/x")
    os.symlink(outside / "f.h5", res / "f.h5")
    with pytest.raises(ConfigError, match="symlink"):
        output_stem(res, "f")


def test_upload(tmp_path):
    p = save_upload(tmp_path, "..\\..\\evil name.csv", b"t,road\n0,0\n1,0.01\n2,0\n")
    assert p.parent == (tmp_path / "uploads").resolve() and p.name == "evil_name.csv"
    with pytest.raises(ConfigError, match="upload"):
        save_upload(tmp_path, "x.csv", b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="upload"):
        save_upload(tmp_path, "x.csv", b"time,z\n0,0\n")
    with pytest.raises(ConfigError, match="upload"):
        save_upload(tmp_path, "x.csv", b"0" * (MAX_UPLOAD_BYTES + 1))
    assert sorted(q.name for q in (tmp_path / "uploads").iterdir()) == ["evil_name.csv"]


def test_options_cover_the_registry_and_its_validation():
    table = controller_options()
    assert list(table) == list(CONTROLLERS)
    for name, opts in table.items():
        # every listed key is accepted by the factory with its default value
        for o in opts:
            if o.default:
                required = {"hybrid": {"alpha": "1"}, "replay": {"file": "v.npy"}}.get(name, {})
                parse_controller(controller_spec(name, {o.key: o.default, **required}))
        # and nothing else is
        with pytest.raises(SpecError):
            parse_controller(controller_spec(name, {"not_an_option": "1"}))
    pid = {o.key: o for o in table["pid"]}
    assert (pid["kp"].unit, pid["kd"].unit, pid["tf"].unit) == ("N/m", "N s/m", "s")
    assert pid["kp"].default == "20000.0" and ">= 0" in pid["kp"].valid
    hyb = {o.key: o for o in table["hybrid"]}
    assert hyb["alpha"].required and hyb["alpha"].valid == "[0, 1] [-]"
    assert {o.key: o for o in table["constant"]}["voltage"].unit == "V"


def test_specs():
    assert controller_spec("pid", {"kp": " 1 ", "ki": ""}) == "pid:kp=1"
    assert controller_spec("passive", {}) == "passive"
    assert (
        road_spec("sine", {"amplitude": "0.01", "frequency": "3"})
        == "sine:amplitude=0.01,frequency=3"
    )
    with pytest.raises(ConfigError):
        road_spec("wave", {})


def test_request_equals_cli_config(tmp_path):
    cfg, stem, backend = parse_request(
        {"duration": "3", "seed": "2", "dt": "", "out": "x"}, tmp_path
    )
    assert cfg == SimulationConfig.build(duration=3.0, seed=2)
    assert backend == "simulation" and stem.name == "x"
    with pytest.raises(ConfigError, match="^seed"):
        parse_request({"seed": "x"}, tmp_path)
    with pytest.raises(ConfigError, match="^controller"):
        parse_request({"controller": 3}, tmp_path)


def test_decimate_keeps_the_worst_step_time():
    cfg = SimulationConfig.build(controller="fuzzy-pid", duration=1.0)
    spans = []
    run(cfg, progress=lambda sp: spans.append((sp, sp.latency_s.copy())), chunk=50)
    nxt, got = 0, []
    for sp, lat in spans:
        sp = type(sp)(**{**sp.__dict__, "latency_s": lat})
        rows, nxt = decimate(sp, 10, nxt)
        got.append(rows)
        if rows["t"].size:
            i = int(round(rows["t"][0] * 1000))
            lo = max(i - 9, sp.i0)
            assert rows["step_us"][0] == pytest.approx(lat[lo - sp.i0 : i - sp.i0 + 1].max() * 1e6)
    t = np.concatenate([g["t"] for g in got])
    np.testing.assert_allclose(t, np.arange(0, 1.0, 0.01), atol=1e-12)
    assert np.isfinite(np.concatenate([g["kp"] for g in got])).all()


def test_manager_runs_and_saves(tmp_path):
    m = RunManager(tmp_path)
    r = m.wait(m.submit({"duration": 1.5, "controller": "skyhook", "out": "a/b"}).id)
    assert r.state == "done"
    assert r.files[:2] == ["a/b.h5", "a/b.csv"]
    assert [p["path"] for p in m.past_runs()] == ["a/b.h5"]
    ref = run(SimulationConfig.build(duration=1.5, controller="skyhook"))
    assert ref.metrics["rms_body_acc"] == r.metrics["rms_body_acc"]
    with pytest.raises(ConfigError, match="^id"):
        m.get("zz")


def test_json_safe():
    assert json_safe({"a": float("nan"), "b": np.float64(2.0), "c": (1, np.inf)}) == {
        "a": None, "b": 2.0, "c": [1, None]}  # fmt: skip


def test_token_policy():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4")
    assert choose_token("127.0.0.1", None) is None
    assert len(choose_token("0.0.0.0", None)) >= 24
    assert choose_token("0.0.0.0", "t") == "t"


def test_token_middleware_websocket_refused():
    sent = []

    async def app(scope, receive, send):  # pragma: no cover - must not be reached
        raise AssertionError("reached the app")

    async def send(msg):
        sent.append(msg)

    mw = TokenMiddleware(app, "tok")
    asyncio.run(mw({"type": "websocket", "headers": [], "query_string": b""}, None, send))
    assert sent == [{"type": "websocket.close", "code": 1008}]


def test_study_job_progress_and_stop(tmp_path):
    from semiactive.app.study import StudyJob

    job = StudyJob(tmp_path / "s", quick=True, jobs=1)
    assert "--quick" in job.cmd and job.cmd[1:4] == ["-m", "semiactive", "reproduce"]
    job.stop()
    job.proc.wait(30)
    assert job.state in ("stopped", "failed") and job.report() is None
    (tmp_path / "s" / "study.json").write_text('{"runs": [1, 2, 3, 4]}')
    (tmp_path / "s" / "runs").mkdir(exist_ok=True)
    for i in range(3):
        (tmp_path / "s" / "runs" / f"r{i}.h5").write_bytes(b"")
    assert job.progress() == (3, 4)
    assert job.info()["total"] == 4
