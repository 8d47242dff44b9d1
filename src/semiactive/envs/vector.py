"""Many quarter cars stepped in one compiled call: the vector form of ``QuarterCar-v0``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from semiactive.base.errors import ConfigError
from semiactive.envs._core import NON_FINITE, OUT_OF_BOUNDS, TRUNCATED, CarBatch, build_config
from semiactive.envs.quarter_car import draw_seed, spaces_of
from semiactive.simulation.config import SimulationConfig


class QuarterCarVectorEnv(VectorEnv):
    """``num_envs`` quarter cars of :class:`~semiactive.envs.QuarterCarEnv`, stepped together.

    Made by ``gymnasium.make_vec("semiactive/QuarterCar-v0", num_envs=N,
    vectorization_mode="vector_entry_point")`` (or directly).  Every :meth:`step` advances
    all cars by one control period in one compiled call
    (:func:`semiactive.envs._core.batch_step`, a numba ``prange`` over the cars, each car
    running the advance and observe functions of the simulation loop), not N Python loops.

    Parameters
    ----------
    num_envs : int
        Number of cars, >= 1.
    config, action, w_comfort, w_travel, w_tyre, divergence_penalty, **fields :
        As for :class:`~semiactive.envs.QuarterCarEnv` (the same defaults).
    parallel : bool, optional
        Step the cars on all of numba's threads (``numba.set_num_threads`` sets how many)
        or on one; default: parallel from 64 cars.

    Notes
    -----
    Car ``i`` behaves as a :class:`~semiactive.envs.QuarterCarEnv` reset with seed
    ``seed + i`` (observations and rewards bit for bit; ``tests/envs`` checks car 0), and
    draws the run seeds of its later episodes from its own generator in the same way.

    Autoreset: ``next_step`` (``metadata["autoreset_mode"]``): the step that ends a car's
    episode returns its final observation with ``terminated`` or ``truncated``; at the next
    :meth:`step` that car starts its new episode (its action is ignored, its reward is 0 and
    its observation the first of the new episode).  ``infos["diverged"]`` (bool, per car)
    marks terminations by divergence, ``infos["run_seed"]`` the run seed of each car's
    episode.

    Memory: a random road is held per car for one episode: ``num_envs * (duration *
    control_rate * n_sub + 1) * 8`` bytes (n_sub integration steps per control period,
    2 for ``paper-sim`` at 1 kHz): 80 MB for 1000 cars and the default 5 s episodes, 160 MB
    for 10 s.  A deterministic road (sine, bump, file) is held once.  Each new episode of a
    random road synthesises its road (about 1 ms for the default road, 13 ms for the
    harmonic ISO 8608 method), in Python, car by car, at the step that starts it.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: SimulationConfig | None = None, *,
                 action: str = "normalised", w_comfort: float = 1.0, w_travel: float = 1.0,
                 w_tyre: float = 1.0, divergence_penalty: float = 1e4,
                 parallel: bool | None = None, render_mode: str | None = None,
                 **fields: Any) -> None:  # fmt: skip
        fields.pop("max_episode_steps", None)  # set by make_vec only from a spec that has it
        self.config = build_config(config, fields)
        self._batch = CarBatch(self.config, num_envs, action=action, w_comfort=w_comfort,
                               w_travel=w_travel, w_tyre=w_tyre,
                               divergence_penalty=divergence_penalty,
                               parallel=parallel)  # fmt: skip
        self.num_envs = self._batch.n
        self.single_observation_space, self.single_action_space = spaces_of(self._batch)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names: tuple[str, ...] = self._batch.slot_names
        self.render_mode = render_mode
        self._rngs: list[np.random.Generator] = []
        self._needs_reset = np.zeros(self.num_envs, dtype=np.bool_)
        self._act = np.zeros(self.num_envs)
        self._started = False

    @property
    def v_max(self) -> float:
        """Voltage saturation [V]."""
        return self._batch.v_max

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start new episodes of every car: car ``i`` with run seed ``seed + i`` (or
        ``seed[i]`` for a list); without ``seed`` at the first reset the configuration's
        ``seed`` plays its part, later each car draws from its generator."""
        n = self.num_envs
        if seed is None and not self._rngs:
            seed = self.config.seed
        if seed is None:
            seeds = [draw_seed(r) for r in self._rngs]
        else:
            seeds = list(seed) if isinstance(seed, list | tuple | np.ndarray) else [
                int(seed) + i for i in range(n)
            ]  # fmt: skip
            if len(seeds) != n:
                raise ConfigError("seed", seed, f"an int or {n} ints (one per car)")
            seeds = [int(s) for s in seeds]
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        b = self._batch
        b.prepare(np.arange(n), np.array(seeds))
        b.step(None)
        self._needs_reset[:] = False
        self._started = True
        return b.obs.copy(), {"run_seed": b.seeds.copy()}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Hold ``actions`` (shape ``(num_envs, 1)`` or ``(num_envs,)``) for one period."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        b = self._batch
        a = np.asarray(actions, dtype=np.float64)
        if a.size != self.num_envs:
            raise ConfigError("actions", a.shape, f"{self.num_envs} commands, shape (n, 1)")
        self._act[:] = a.reshape(-1)
        restart = np.flatnonzero(self._needs_reset)
        if restart.size:
            b.prepare(restart, np.array([draw_seed(self._rngs[i]) for i in restart]))
        b.step(self._act)
        st = b.status
        terminated = (st == NON_FINITE) | (st == OUT_OF_BOUNDS)
        truncated = st == TRUNCATED
        self._needs_reset[:] = terminated | truncated
        infos = {"diverged": terminated.copy(), "run_seed": b.seeds.copy()}
        return b.obs.copy(), b.reward.copy(), terminated, truncated, infos

    def reason(self, i: int) -> str:
        """Why car ``i`` ended its last episode (or ``running``)."""
        return self._batch.reason(i)
