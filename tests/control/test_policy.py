"""The ``policy`` controller: the compiled step against a numpy twin, the file format, and a
policy run by ``simulate`` against the same policy acting in the Gymnasium environment."""

from __future__ import annotations

import numpy as np
import pytest

from semiactive import simulate
from semiactive.base.errors import ConfigError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.policy import Policy, PolicyWeights, load_policy, policy_step, save_policy
from semiactive.control.registry import parse_controller
from semiactive.models.damper import SpencerDamper
from semiactive.models.vehicle import QuarterCar

NAMES = ("body_vel", "susp_vel", "susp_travel", "body_acc")


def _numpy_policy_volts(w: PolicyWeights, meas: np.ndarray, v_max: float) -> float:
    """Independent twin of :func:`policy_step` (module docstring of control.policy)."""
    x = np.array([(meas[getattr(M.Meas, s)] - m) / sc
                  for s, m, sc in zip(w.obs_names, w.obs_mean, w.obs_scale, strict=True)])  # fmt: skip
    if w.W1 is None:
        a = float(np.dot(w.w, x) + w.b)
    else:
        a = float(np.dot(w.w, np.tanh(w.W1 @ x + w.b1)) + w.b)
    a = np.tanh(a) if w.squash == "tanh" else a
    return (a + 1.0) * 0.5 * v_max if w.action == "normalised" else a


def _weights(rng, hidden, action="normalised", squash="tanh"):
    n = len(NAMES)
    kw = {}
    if hidden:
        kw = {"W1": rng.normal(size=(hidden, n)), "b1": rng.normal(size=hidden)}
    return PolicyWeights(NAMES, w=rng.normal(size=hidden or n), b=float(rng.normal()),
                         obs_mean=rng.normal(size=n) * 0.01, obs_scale=rng.uniform(0.1, 2, n),
                         action=action, squash=squash, **kw)  # fmt: skip


@pytest.mark.parametrize("hidden", [0, 5])
@pytest.mark.parametrize("action, squash", [("normalised", "tanh"), ("volts", "none")])
def test_compiled_step_equals_the_numpy_twin(hidden, action, squash):
    rng = np.random.default_rng(hidden)
    w = _weights(rng, hidden, action, squash)
    ctl = Policy(w)
    ctx = ControlContext(QuarterCar.resolve("paper-sim"), SpencerDamper.resolve("paper"), 1e-3,
                         2.25, 0)  # fmt: skip
    ctl.setup(ctx)
    fp, ip, st = ctl.packed_arrays()
    log = np.zeros(1)
    for _ in range(50):
        meas = rng.normal(size=M.N_MEAS)
        v = policy_step(fp, ip, st, meas, log)
        assert v == pytest.approx(_numpy_policy_volts(w, meas, 2.25), rel=1e-13, abs=1e-13)


def test_file_round_trip_and_bad_files(tmp_path):
    w = _weights(np.random.default_rng(1), 3)
    p = save_policy(tmp_path / "p.npz", w)
    back = load_policy(p)
    assert back.obs_names == w.obs_names and back.action == w.action
    for a, b in ((back.w, w.w), (back.W1, w.W1), (back.b1, w.b1), (back.obs_scale, w.obs_scale)):
        np.testing.assert_array_equal(a, b)
    assert back.b == w.b
    np.savez(tmp_path / "bad.npz", obs_names=np.array(["body_vel"]), w=np.ones(1), gain=1.0)
    with pytest.raises(ConfigError, match="gain"):
        load_policy(tmp_path / "bad.npz")
    with pytest.raises(ConfigError, match="obs_names"):
        PolicyWeights(("body_speed",), w=np.ones(1))
    with pytest.raises(ConfigError, match=r"policy\.w"):
        PolicyWeights(NAMES, w=np.ones(2))
    with pytest.raises(ConfigError, match="obs_scale"):
        PolicyWeights(("body_vel",), w=np.ones(1), obs_scale=np.zeros(1))


def test_a_policy_needs_the_channels_it_reads(tmp_path):
    p = save_policy(tmp_path / "f.npz", PolicyWeights(("damper_force_meas",), w=np.ones(1)))
    with pytest.raises(ConfigError, match="damper_force"):
        simulate(controller=f"policy:file={p}", sensors="car", duration=1.0)


def test_policy_in_simulate_acts_as_in_the_environment(tmp_path):
    """``simulate(controller="policy:file=...")`` commands, step by step, what the same
    policy (numpy) commands on the environment's observation when the environment replays
    the run's voltages: the compiled controller sees the environment's observation."""
    pytest.importorskip("gymnasium", reason="gymnasium not installed (the rl extra)")
    from semiactive.envs import QuarterCarEnv

    road = "iso8608:class=D,speed=15,method=filter"
    w = _weights(np.random.default_rng(5), 4)
    p = save_policy(tmp_path / "pol.npz", w)
    r = simulate(controller=parse_controller(f"policy:file={p}"), road=road, sensors="car",
                 duration=1.0, seed=3)  # fmt: skip
    env = QuarterCarEnv(road=road, sensors="car", duration=1.0, action="volts")
    names = env.observation_names
    cols = [names.index(s) for s in w.obs_names]
    obs, _ = env.reset(seed=3)
    v_max = env.v_max
    mine = []
    for v in r["voltage"]:
        mine.append(float(np.clip((w(obs[cols]) + 1.0) * 0.5 * v_max, 0.0, v_max)))
        obs, *_ = env.step(np.array([v]))
    np.testing.assert_allclose(mine, r["voltage"], rtol=0, atol=1e-12)
    assert np.ptp(r["voltage"]) > 0.1  # the policy does act
