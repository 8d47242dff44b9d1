"""The quarter car with an MR damper as a Gymnasium environment (``semiactive/QuarterCar-v0``)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from semiactive.envs._core import (
    NON_FINITE,
    OUT_OF_BOUNDS,
    TRUNCATED,
    CarBatch,
    RewardTerms,
    build_config,
)
from semiactive.simulation.config import SimulationConfig

_SEED_HIGH = 2**31 - 1  # run seeds drawn for episodes after the first: [0, 2^31 - 1)


def draw_seed(rng: np.random.Generator) -> int:
    """The run seed of the next episode, drawn from the environment's generator."""
    return int(rng.integers(0, _SEED_HIGH))


def spaces_of(batch: CarBatch) -> tuple[spaces.Box, spaces.Box]:
    """(observation space, action space) of one car of ``batch``."""
    n = len(batch.slot_names)
    obs = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
    if batch.action == "normalised":
        act = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    else:
        act = spaces.Box(0.0, batch.v_max, shape=(1,), dtype=np.float32)
    return obs, act


class QuarterCarEnv(gym.Env):
    """Quarter car with an MR damper over a road; the agent commands the damper.

    One episode is one run of :func:`semiactive.simulate` over one road realisation (one
    run seed) for ``duration`` seconds at ``control_rate``, the agent in place of the
    controller: each :meth:`step` holds its command for one control period.

    Parameters
    ----------
    config : SimulationConfig, optional
        The run (its ``controller`` must be left unset).  Without it the fields below build
        one, with the environments' defaults road
        ``iso8608:class=C,speed=20,method=filter`` and ``duration = 5`` s.
    action : {"normalised", "volts"}
        Action space: ``Box(-1, 1, (1,))`` mapped linearly to [0, v_max] (the default), or
        the voltage itself, ``Box(0, v_max, (1,))`` [V].  Commands outside are saturated
        (NaN: 0 V), as the closed loop does.
    w_comfort : float
        Weight of the squared Wk-weighted body acceleration [1/(m/s^2)^2], default 1.
    w_travel : float
        Weight of the squared suspension travel relative to the stroke [-], default 1.
    w_tyre : float
        Weight of the squared dynamic tyre load relative to the static load [-], default 1.
    divergence_penalty : float
        Cost of the step at which the state diverges (the episode then terminates),
        default 1e4 (more than a whole episode of 5000 steps costs on a class C road).
    **fields
        Any field of :class:`~semiactive.simulation.SimulationConfig`: ``vehicle``,
        ``damper``, ``road``, ``sensors``, ``duration``, ``control_rate``, ``seed``, ``dt``,
        ``parallel_damping``, ``stroke`` (``settle`` and ``sample_rate`` have no effect).

    Attributes
    ----------
    observation_names : tuple of str
        Measurement slot of each observation entry
        (:func:`semiactive.envs.observation_slots`).
    config : SimulationConfig
        The run configuration.
    v_max : float
        Voltage saturation [V].

    Notes
    -----
    **Observation** (float64): the slots of the measurement vector a compiled controller
    sees (:mod:`semiactive.control.measurements`) that the sensor set provides, without
    ``t`` and ``dt``: the seven estimates (``body_disp``, ``wheel_disp``, ``body_vel``,
    ``wheel_vel``, ``susp_vel``, ``damper_force``, ``road``) and the measured slots of its
    channels.  With a real set (``car``: 10 slots) the estimates are the Kalman filter's and
    the true state is never observed; with ``ideal`` (13 slots) every slot is the true
    value, the upper bound.

    **Reward** (the environment's judgement, so it reads the true state, which the agent
    does not see): at the end of each step, at time t,

        r = -( w_comfort a_w(t)^2 + w_travel ((zs - zu)/stroke)^2
               + w_tyre (kt (zu - zr) / ((ms + mu) g))^2 )

    with a_w the true body acceleration through the ISO 2631-1 Wk filter of the metrics
    (:func:`semiactive.metrics.weighting_sos` at the control rate, started at rest at
    t = 0, so a_w over an episode is the metric's weighted acceleration of the same run, bit
    for bit), ``stroke`` the configuration's travel limit (the vehicle's by default) and
    g = 9.80665 m/s^2.  The mean reward of an episode is thus minus the weighted sum of
    the mean squares behind ``rms_body_acc_wk`` (settle 0), the travel and the dynamic tyre
    load (over t_1 .. t_n, where the run's record holds t_0 .. t_{n-1}).  ``info``
    carries the three terms (``aw`` [m/s^2], ``travel_ratio``, ``tyre_load_ratio``) and
    the time ``t`` [s].

    **Episodes**: :meth:`reset` with ``seed`` runs the road and sensor noise of run seed
    ``seed`` (the same as ``simulate(seed=seed)``); without it the next run seed is drawn
    from the environment's generator (seeded by the last ``seed``, or by the configuration's
    ``seed`` at the first reset), so a sequence of episodes is reproducible bit for bit.
    ``truncated`` is True after ``duration * control_rate`` steps; ``terminated`` is True
    when the state diverges (non-finite, or beyond the physical bounds of
    :meth:`semiactive.simulation.Plant.limits`), with the reason in ``info["reason"]``; the
    observation is then the last finite one.
    """

    metadata = {"render_modes": []}

    def __init__(self, config: SimulationConfig | None = None, *, action: str = "normalised",
                 w_comfort: float = 1.0, w_travel: float = 1.0, w_tyre: float = 1.0,
                 divergence_penalty: float = 1e4, render_mode: str | None = None,
                 **fields: Any) -> None:  # fmt: skip
        self.config = build_config(config, fields)
        self._batch = CarBatch(self.config, 1, action=action, w_comfort=w_comfort,
                               w_travel=w_travel, w_tyre=w_tyre,
                               divergence_penalty=divergence_penalty)  # fmt: skip
        self.observation_space, self.action_space = spaces_of(self._batch)
        self.observation_names: tuple[str, ...] = self._batch.slot_names
        self.render_mode = render_mode
        self._act = np.zeros(1)
        self._started = False
        self._ended = False

    @property
    def v_max(self) -> float:
        """Voltage saturation [V]."""
        return self._batch.v_max

    @property
    def run_seed(self) -> int:
        """Run seed of the current episode (road and sensor noise)."""
        return int(self._batch.seeds[0])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; returns the first observation and ``info``."""
        if seed is None and self._np_random is None:
            seed = self.config.seed
        super().reset(seed=seed)
        run_seed = int(seed) if seed is not None else draw_seed(self.np_random)
        b = self._batch
        b.prepare(np.zeros(1, dtype=np.int64), np.array([run_seed]))
        b.step(None)
        self._started, self._ended = True, False
        return b.obs[0].copy(), self._info(0.0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for one control period."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._ended:
            raise gym.error.ResetNeeded("the episode has ended: call reset()")
        self._act[0] = np.asarray(action, dtype=np.float64).reshape(-1)[0]
        b = self._batch
        b.step(self._act)
        code = int(b.status[0])
        terminated = code in (NON_FINITE, OUT_OF_BOUNDS)
        truncated = code == TRUNCATED
        self._ended = terminated or truncated
        info = self._info(int(b.kk[0]) * b.period)
        if terminated:
            info = {"t": info["t"], "diverged": True, "reason": b.reason(0)}
        return b.obs[0].copy(), float(b.reward[0]), terminated, truncated, info

    def _info(self, t: float) -> dict[str, Any]:
        tm = self._batch.terms[0]
        return {
            "t": t,
            "aw": float(tm[RewardTerms.aw]),
            "travel_ratio": float(tm[RewardTerms.travel_ratio]),
            "tyre_load_ratio": float(tm[RewardTerms.tyre_load_ratio]),
        }
