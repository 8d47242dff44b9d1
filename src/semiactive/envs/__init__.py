"""Gymnasium environments of the quarter car with an MR damper (needs the ``rl`` extra).

``import semiactive.envs`` registers, with :func:`gymnasium.register`:

* ``semiactive/QuarterCar-v0``: the ``ideal`` sensor set (the agent observes the true
  state, an upper bound);
* ``semiactive/QuarterCarMeasured-v0``: the ``car`` sensor set (two accelerometers and a
  travel sensor; the agent observes their outputs and the Kalman estimates, never the true
  state).

Both take the options of :class:`QuarterCarEnv` (any field of
:class:`~semiactive.simulation.SimulationConfig`, ``action``, the reward weights) and have
a vector form, :class:`QuarterCarVectorEnv`, that steps all cars in one compiled call::

    import gymnasium as gym
    import semiactive.envs  # registers the environments

    env = gym.make("semiactive/QuarterCar-v0", road="iso8608:class=D,speed=15")
    obs, info = env.reset(seed=1)
    envs = gym.make_vec("semiactive/QuarterCar-v0", num_envs=1000,
                        vectorization_mode="vector_entry_point")

``semiactive`` itself never imports this package (nor Gymnasium); the user guide page
``docs/guide/gymnasium.md`` describes observation, action, reward and episodes.
"""

from __future__ import annotations

try:
    import gymnasium as gym
except ModuleNotFoundError as exc:  # pragma: no cover - exercised where gymnasium is absent
    raise ModuleNotFoundError(
        "semiactive.envs needs gymnasium >= 1.0: python -m pip install 'semiactive[rl]'",
        name="gymnasium",
    ) from exc

from semiactive.envs._core import DEFAULT_DURATION, DEFAULT_ROAD, observation_slots
from semiactive.envs.quarter_car import QuarterCarEnv
from semiactive.envs.vector import QuarterCarVectorEnv

#: Registered environment ids and the keyword arguments they fix.
ENV_IDS: dict[str, dict[str, str]] = {
    "semiactive/QuarterCar-v0": {"sensors": "ideal"},
    "semiactive/QuarterCarMeasured-v0": {"sensors": "car"},
}


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (done on import; repeated calls do nothing)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="semiactive.envs.quarter_car:QuarterCarEnv",
            vector_entry_point="semiactive.envs.vector:QuarterCarVectorEnv",
            kwargs=dict(kwargs),
            disable_env_checker=False,
        )


register_envs()

__all__ = [
    "DEFAULT_DURATION",
    "DEFAULT_ROAD",
    "ENV_IDS",
    "QuarterCarEnv",
    "QuarterCarVectorEnv",
    "observation_slots",
    "register_envs",
]
