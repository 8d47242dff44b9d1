"""Gymnasium environments (``semiactive.envs``): contract, reproducibility, and agreement with
the step-by-step simulator, with :func:`semiactive.simulate` and with the ISO 2631 metric."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="gymnasium not installed (the rl extra)")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import semiactive.envs as E  # noqa: E402
from semiactive import simulate  # noqa: E402
from semiactive.base.errors import ConfigError  # noqa: E402
from semiactive.control import measurements as M  # noqa: E402
from semiactive.metrics import apply_weighting  # noqa: E402
from semiactive.metrics.performance import static_tyre_load  # noqa: E402
from semiactive.models.vehicle import QuarterCar  # noqa: E402
from semiactive.simulation.plant import STATE_NAMES  # noqa: E402
from semiactive.simulation.stepper import QuarterCarSim  # noqa: E402

ROAD = "iso8608:class=D,speed=15,method=filter"


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out, rew, infos = [obs], [], []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rew.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(out), np.array(rew), infos


def test_semiactive_imports_without_gymnasium():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import semiactive, semiactive.simulation, semiactive.control\n"
        "assert 'semiactive.envs' not in sys.modules\n"
        "try:\n    import semiactive.envs\nexcept ModuleNotFoundError as e:\n"
        "    assert 'semiactive[rl]' in str(e), e\nelse:\n    raise SystemExit('imported')\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_envs_import_no_upper_layer():
    """envs sits above simulation and below studies: importing it loads no studies, app,
    cli or rig module."""
    code = (
        "import sys, semiactive.envs\n"
        "bad = [m for m in sys.modules if m.split('.')[:2] in (['semiactive', 'studies'],"
        " ['semiactive', 'app'], ['semiactive', 'cli'], ['semiactive', 'rig'])]\n"
        "assert not bad, bad\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_registered_ids_and_make_vec_returns_a_vector_env():
    for env_id in E.ENV_IDS:
        assert env_id in gym.registry
    envs = gym.make_vec("semiactive/QuarterCar-v0", num_envs=4,
                        vectorization_mode="vector_entry_point", duration=1.0)  # fmt: skip
    assert isinstance(envs, gym.vector.VectorEnv)
    assert isinstance(envs.unwrapped, E.QuarterCarVectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (4, 13)
    assert envs.action_space.shape == (4, 1)


@pytest.mark.parametrize(
    "env_id, kwargs",
    [(i, {}) for i in E.ENV_IDS]
    + [("semiactive/QuarterCar-v0", {"sensors": "car"}),
       ("semiactive/QuarterCar-v0", {"sensors": "ideal", "action": "volts"})],
)  # fmt: skip
def test_check_env_passes(env_id, kwargs):
    env = gym.make(env_id, duration=1.0, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    # A warning of the checker points at a contract problem; the one expected is that the
    # observation bounds are infinite (physical quantities with no hard bound: documented).
    msgs = [str(w.message) for w in caught if "gymnasium" in str(w.filename)]
    msgs = [m for m in msgs if "observation space m" not in m or "infinity" not in m]
    if kwargs.get("action") == "volts":  # Box(0, v_max): the recommendation, not an error
        msgs = [m for m in msgs if "symmetric and normalized" not in m]
    assert not msgs, msgs


def test_observation_slots_never_the_true_state_with_real_sensors():
    assert E.observation_slots("ideal") == tuple(n for n in M.MEAS_NAMES if n not in ("t", "dt"))
    car = E.observation_slots("car")
    assert car == ("body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc", "wheel_acc",
                   "susp_travel", "susp_vel", "damper_force", "road")  # fmt: skip
    env = E.QuarterCarEnv(sensors="car", road=ROAD, duration=1.0, action="volts")
    obs, _ = env.reset(seed=3)
    b = env.unwrapped._batch
    vs = []
    for _ in range(200):
        obs, *_ = env.step(np.array([1.0]))
        vs.append((obs[car.index("body_vel")], b.S[0, 2]))
    est, true = np.array(vs).T
    assert np.all(np.isfinite(obs))
    assert not np.array_equal(est, true)  # the Kalman estimate, not the state
    assert np.corrcoef(est, true)[0, 1] > 0.9  # ... of the state


@pytest.mark.parametrize("sensors", ["ideal", "car"])
def test_env_follows_the_stepper_bit_for_bit(sensors):
    """The environment's car and :class:`QuarterCarSim` under the same voltages: the same
    states and measurement vectors, every step."""
    rng = np.random.default_rng(7)
    volts = rng.uniform(-0.5, 3.0, 1000)  # outside [0, v_max] too: both saturate
    env = E.QuarterCarEnv(road=ROAD, duration=1.0, sensors=sensors, action="volts")
    sim = QuarterCarSim(env.config)
    b = env._batch
    obs, _ = env.reset(seed=11)
    m, _ = sim.reset(seed=11)
    slots = [getattr(M.Meas, n) for n in env.observation_names]
    for k, v in enumerate(volts):
        np.testing.assert_array_equal(obs, sim.measurement_array[slots], err_msg=f"step {k}")
        np.testing.assert_array_equal(b.S[0], sim.state, err_msg=f"step {k}")
        obs, *_ = env.step(np.array([v]))
        m = sim.step(v)[0]
    assert m is not None and sim.done and env._ended


@pytest.mark.parametrize("sensors", ["ideal", "car"])
def test_constant_voltage_episode_equals_simulate_and_the_metric(sensors):
    """Action 1 V throughout = ``simulate(controller="constant:voltage=1")``: states,
    observations and the reward's terms equal its output columns and its Wk-weighted
    acceleration bit for bit."""
    dur, seed = 2.0, 5
    env = E.QuarterCarEnv(road=ROAD, duration=dur, sensors=sensors, action="volts",
                          w_comfort=1.0, w_travel=2.0, w_tyre=3.0)  # fmt: skip
    r = simulate(road=ROAD, duration=dur, sensors=sensors, seed=seed,
                 controller="constant:voltage=1")  # fmt: skip
    n = r["t"].size
    obs, _ = env.reset(seed=seed)
    states, observations, rewards, terms = [env._batch.S[0].copy()], [obs], [], []
    for _ in range(n):
        obs, rew, term, trunc, info = env.step(np.array([1.0]))
        states.append(env._batch.S[0].copy())
        observations.append(obs)
        rewards.append(rew)
        terms.append((info["aw"], info["travel_ratio"], info["tyre_load_ratio"]))
        assert not term
    assert trunc
    states, observations = np.array(states)[:n], np.array(observations)[:n]
    for j, c in enumerate(STATE_NAMES):
        np.testing.assert_array_equal(states[:, j], r[c], err_msg=c)
    col = {n: (f"meas_{n}" if M.MEAS_KIND[n] == "measured" else f"est_{n}") for n in M.MEAS_NAMES}
    col.update(body_acc="meas_body_acc", wheel_acc="meas_wheel_acc", susp_travel="meas_susp_travel",
               voltage_eff="meas_command", damper_force_meas="meas_damper_force",
               road_meas="meas_road")  # fmt: skip
    checked = 0
    for q, name in enumerate(env.observation_names):
        if col[name] in r.output_columns():
            np.testing.assert_array_equal(observations[:, q], r[col[name]], err_msg=name)
            checked += 1
    assert checked >= 8
    # Reward at step k (the state at t_{k+1}) from the run's columns and the metric's filter.
    aw = apply_weighting(r["body_acc"], 1000.0, "wk")  # the control rate
    veh = QuarterCar.resolve("paper-sim")
    travel = r["susp_travel"] / veh.stroke
    tyre = veh.kt * r["tyre_defl"] / static_tyre_load(veh.ms, veh.mu)
    terms = np.array(terms)[: n - 1]
    np.testing.assert_array_equal(terms[:, 0], aw[1:])
    np.testing.assert_array_equal(terms[:, 1], travel[1:])
    np.testing.assert_array_equal(terms[:, 2], tyre[1:])
    expect = -(aw[1:] ** 2 + 2.0 * travel[1:] ** 2 + 3.0 * tyre[1:] ** 2)
    np.testing.assert_allclose(np.array(rewards)[: n - 1], expect, rtol=1e-15, atol=0)
    rms = float(np.sqrt(np.mean(aw**2)))
    assert rms == pytest.approx(r.metrics["rms_body_acc_wk"], rel=1e-12)


def test_reset_with_a_seed_is_reproducible_and_seeds_differ():
    env = gym.make("semiactive/QuarterCarMeasured-v0", road=ROAD, duration=1.0)
    acts = np.random.default_rng(1).uniform(-1, 1, (1000, 1)).astype(np.float32)
    o1, r1, _ = _rollout(env, 4, acts)
    o2, r2, _ = _rollout(env, 4, acts)
    o3, r3, _ = _rollout(env, 5, acts)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert len(r1) == 1000  # truncated at duration * control_rate steps
    assert not np.array_equal(o1, o3)
    # Episodes after a seeded reset draw their run seeds reproducibly.
    env.reset(seed=9)
    seeds_a = [env.reset()[0] for _ in range(2)]
    env.reset(seed=9)
    seeds_b = [env.reset()[0] for _ in range(2)]
    np.testing.assert_array_equal(np.array(seeds_a), np.array(seeds_b))
    assert not np.array_equal(seeds_a[0], seeds_a[1])


def test_normalised_action_maps_to_volts():
    a = E.QuarterCarEnv(road=ROAD, duration=1.0, action="normalised")
    v = E.QuarterCarEnv(road=ROAD, duration=1.0, action="volts")
    assert a.action_space.low[0] == -1 and a.action_space.high[0] == 1
    assert v.action_space.high[0] == np.float32(v.v_max)
    acts = np.random.default_rng(2).uniform(-1, 1, 300)
    oa, ra, _ = _rollout(a, 1, acts[:, None])
    ov, rv, _ = _rollout(v, 1, ((acts + 1.0) * 0.5 * v.v_max)[:, None])
    np.testing.assert_array_equal(oa, ov)
    np.testing.assert_array_equal(ra, rv)


@pytest.mark.parametrize("how", ["bounds", "nan"])
def test_divergence_terminates_with_the_reason(how):
    env = E.QuarterCarEnv(road=ROAD, duration=1.0, divergence_penalty=123.0)
    obs0, _ = env.reset(seed=1)
    env.step(np.array([0.0]))
    b = env._batch
    if how == "bounds":
        b.lim[0, :] = 1e-12  # every bound below the state's size
    else:
        b.S[0, 0] = np.nan
    before = b.obs[0].copy()
    obs, rew, term, trunc, info = env.step(np.array([0.0]))
    assert term and not trunc and rew == -123.0
    assert info["diverged"] and "diverged at t = 0.002 s" in info["reason"]
    assert ("non-finite" in info["reason"]) == (how == "nan")
    np.testing.assert_array_equal(obs, before)  # the last finite observation
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.array([0.0]))


@pytest.mark.parametrize("parallel", [True, False])
def test_vector_env_cars_reproduce_the_single_env_across_autoresets(parallel):
    """Car i of the vector env (the prange kernel, or the serial one) is the single env
    reset with seed + i, then autoreset twice, bit for bit."""
    n, seed, steps = 3, 20, 2102  # two 1 s episodes and the start of a third
    envs = gym.make_vec("semiactive/QuarterCarMeasured-v0", num_envs=n, road=ROAD, duration=1.0,
                        vectorization_mode="vector_entry_point", parallel=parallel)  # fmt: skip
    assert envs.unwrapped._batch.parallel is parallel
    acts = np.random.default_rng(3).uniform(-1.2, 1.2, (steps, n, 1)).astype(np.float32)
    obs, info = envs.reset(seed=seed)
    np.testing.assert_array_equal(info["run_seed"], seed + np.arange(n))
    vo, vr, vterm, vtrunc = [obs], [], [], []
    for a in acts:
        obs, rew, term, trunc, info = envs.step(a)
        assert envs.observation_space.contains(obs)
        vo.append(obs)
        vr.append(rew)
        vterm.append(term)
        vtrunc.append(trunc)
    vo, vr, vtrunc = np.array(vo), np.array(vr), np.array(vtrunc)
    assert not np.any(vterm)
    ends = np.flatnonzero(vtrunc[:, 0])
    np.testing.assert_array_equal(ends, [999, 2000])  # 1000 steps, then a reset step
    assert np.all(vr[1000] == 0.0)  # the reset step of next-step autoreset
    for car in (0, 2):
        env = gym.make("semiactive/QuarterCarMeasured-v0", road=ROAD, duration=1.0)
        obs, _ = env.reset(seed=seed + car)
        so, sr = [obs], []
        for k, a in enumerate(acts[:, car]):
            if k in (1000, 2001):  # where the vector env resets this car
                obs, _ = env.reset()
                so.append(obs)
                sr.append(0.0)
                continue
            obs, rew, *_ = env.step(a)
            so.append(obs)
            sr.append(rew)
        np.testing.assert_array_equal(vo[:, car], np.array(so), err_msg=f"car {car}")
        np.testing.assert_array_equal(vr[:, car], np.array(sr), err_msg=f"car {car}")


def test_vector_env_deterministic_road_is_shared_and_matches():
    envs = E.QuarterCarVectorEnv(num_envs=5, road="sine:amplitude=0.03,frequency=1.5",
                                 duration=1.0, sensors="car")  # fmt: skip
    assert envs._batch.roads.shape[0] == 1
    obs, _ = envs.reset(seed=0)
    a = np.zeros((5, 1))
    for _ in range(50):
        obs, *_ = envs.step(a)
    # Same road, different sensor noise streams (seeds 0..4).
    assert not np.array_equal(obs[0], obs[1])
    single = E.QuarterCarEnv(road="sine:amplitude=0.03,frequency=1.5", duration=1.0,
                             sensors="car")  # fmt: skip
    o, *_ = _rollout(single, 3, np.zeros((50, 1)))
    np.testing.assert_array_equal(o[-1], obs[3])


def test_bad_options_fail_naming_the_field():
    with pytest.raises(ConfigError, match="action"):
        E.QuarterCarEnv(action="amps")
    with pytest.raises(ConfigError, match="controller"):
        E.QuarterCarEnv(controller="skyhook")
    with pytest.raises(ConfigError, match="w_travel"):
        E.QuarterCarEnv(w_travel=-1.0)
    with pytest.raises(ConfigError, match="num_envs"):
        E.QuarterCarVectorEnv(num_envs=0)
    with pytest.raises(ConfigError, match="duration"):
        E.QuarterCarEnv(duration=-1.0)


@pytest.mark.parametrize("sensors", ["ideal", "car"])
def test_random_commands_equal_simulate_of_their_replay(sensors):
    """Random voltages in the environment = ``simulate`` with the ``replay`` controller of
    the same sequence: the state columns bit for bit."""
    from semiactive.control.replay import Replay

    dur, seed = 1.0, 8
    env = E.QuarterCarEnv(road=ROAD, duration=dur, sensors=sensors, action="volts")
    volts = np.random.default_rng(4).uniform(0.0, env.v_max, 1000)
    env.reset(seed=seed)
    states = [env._batch.S[0].copy()]
    for v in volts[:-1]:
        env.step(np.array([v]))
        states.append(env._batch.S[0].copy())
    r = simulate(road=ROAD, duration=dur, sensors=sensors, seed=seed,
                 controller=Replay(voltage=volts))  # fmt: skip
    states = np.array(states)
    np.testing.assert_array_equal(r["voltage"], volts)
    for j, c in enumerate(STATE_NAMES):
        np.testing.assert_array_equal(states[:, j], r[c], err_msg=c)
