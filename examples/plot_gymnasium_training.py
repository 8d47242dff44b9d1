"""
Training a damper policy in the Gymnasium environment
=====================================================

The vector environment ``semiactive/QuarterCarMeasured-v0`` (the ``car`` sensor set: two
accelerometers and a travel sensor, so the policy sees sensor outputs and Kalman estimates,
never the true state) trains a small policy with the cross-entropy method (CEM), a
derivative-free search that needs nothing beyond numpy: each generation draws a
population of parameter vectors, runs every member on the same training roads *at once*
(one car per member and road, all stepped by one compiled call), and refits the sampling
distribution to the best members.

The policy is linear in three slots of the observation, the body velocity, the travel rate
and the travel, squashed by ``tanh`` into the normalised action [-1, 1] (0 to v_max volts).
Saved as an ``.npz`` file it runs as the ``policy`` controller of ``simulate`` (and of the
rig), evaluated in the compiled control step.  It is trained on ISO 8608 class C roads at
20 m/s synthesised by the filter method with seeds 1000-1003, roads of no table of the
study, and evaluated on eight other seeds (9000-9007) against the damper held at 0 V, at
v_max, and an on-off skyhook written on the same observations.  The reward weights travel
25 times its default (``w_travel=25``), so that the softest damper pays for its travel.

On this rough road (the filter method keeps the 1/n^2 spectrum up to short wavelengths)
the damper held at 0 V is hard to beat and skyhook, switching to v_max, is worse:
``simulate`` agrees (``rms_body_acc_wk`` of ``constant:voltage=0`` against ``skyhook``
on these roads).  The numbers printed below are those of the run that built this page.
"""

# %%
# The environments register on import.  Two-second episodes keep the example short.
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import semiactive.envs  # noqa: F401 - registers semiactive/QuarterCar-v0 and -Measured-v0

ENV = "semiactive/QuarterCarMeasured-v0"
OPTIONS = dict(road="iso8608:class=C,speed=20,method=filter", duration=2.0, w_travel=25.0)
TRAIN_SEEDS = [1000, 1001, 1002, 1003]
TEST_SEEDS = list(range(9000, 9008))
probe = gym.make(ENV, **OPTIONS)
names = probe.unwrapped.observation_names
print("observation:", ", ".join(names))
I_VS, I_VREL = names.index("body_vel"), names.index("susp_vel")
SLOTS = ("body_vel", "susp_vel", "susp_travel")  # what the policy reads
COLS = [names.index(n) for n in SLOTS]
SCALE = np.array([0.2, 0.5, 0.02])  # [m/s, m/s, m]: the slots to order one


def episode_costs(policies, seeds):
    """Mean cost per step (minus the mean reward) of each policy on each seed, all cars of
    one vector environment: ``policies(obs) -> actions`` for the (n_policies * n_seeds) cars."""
    n = len(seeds) * policies.n
    envs = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **OPTIONS)
    obs, _ = envs.reset(seed=[s for _ in range(policies.n) for s in seeds])
    total = np.zeros(n)
    steps = 0
    while True:
        obs, reward, terminated, truncated, _ = envs.step(policies(obs))
        total += reward
        steps += 1
        if np.all(terminated | truncated):
            break
    return (-total / steps).reshape(policies.n, len(seeds))


class Linear:
    """``n`` linear policies a = tanh(w . x + b) over the scaled slots x (rows of ``theta``:
    w, then b), each for a block of cars (one car per seed)."""

    def __init__(self, theta, per):
        self.theta, self.n, self.per = np.atleast_2d(theta), len(np.atleast_2d(theta)), per

    def __call__(self, obs):
        th = np.repeat(self.theta, self.per, axis=0)
        x = obs[:, COLS] / SCALE
        return np.tanh(np.sum(x * th[:, :3], axis=1) + th[:, 3])[:, None]


class Fixed:
    """Policies that ignore the observation: a constant action, or on-off skyhook."""

    def __init__(self, kind, per):
        self.kind, self.n, self.per = kind, 1, per

    def __call__(self, obs):
        if self.kind == "skyhook":
            on = obs[:, I_VS] * obs[:, I_VREL] > 0.0
            return np.where(on, 1.0, -1.0)[:, None]
        return np.full((obs.shape[0], 1), 1.0 if self.kind == "v_max" else -1.0)


# %%
# Cross-entropy method: 12 members per generation, the best 3 refit the mean and spread.
rng = np.random.default_rng(0)
mean, std = np.zeros(4), np.full(4, 1.5)
history = []
for generation in range(8):
    pop = mean + std * rng.standard_normal((12, 4))
    cost = episode_costs(Linear(pop, len(TRAIN_SEEDS)), TRAIN_SEEDS).mean(axis=1)
    elite = pop[np.argsort(cost)[:3]]
    mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.05
    history.append((cost.min(), cost.mean()))
    print(f"generation {generation}: best {cost.min():.4f}, mean {cost.mean():.4f}")
print("policy weights (body_vel, susp_vel, susp_travel; bias):", np.round(mean, 2))

# %%
# Evaluation on the held-out seeds: the mean cost per step (lower is better).
n_test = len(TEST_SEEDS)
results = {
    "0 V": episode_costs(Fixed("0 V", n_test), TEST_SEEDS)[0],
    "v_max": episode_costs(Fixed("v_max", n_test), TEST_SEEDS)[0],
    "on-off skyhook": episode_costs(Fixed("skyhook", n_test), TEST_SEEDS)[0],
    "CEM linear": episode_costs(Linear(mean, n_test), TEST_SEEDS)[0],
}
for name, c in results.items():
    print(f"{name:15s} mean cost {c.mean():.4f} (min {c.min():.4f}, max {c.max():.4f})")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
h = np.array(history)
ax1.plot(h[:, 0], "o-", label="best member")
ax1.plot(h[:, 1], "s--", label="population mean")
ax1.set(xlabel="generation", ylabel="cost per step, training roads", title="CEM training")
ax1.legend()
ax2.bar(list(results), [c.mean() for c in results.values()])
ax2.set(ylabel="cost per step, held-out seeds", title="evaluation")
ax2.tick_params(axis="x", labelrotation=20)
fig.tight_layout()
plt.show()

# %%
# The trained policy as a controller of :func:`semiactive.simulate`: the same law, now
# evaluated in the compiled control step (``policy:file=...``), on a held-out road.
import tempfile
from pathlib import Path

from semiactive import simulate
from semiactive.control.policy import PolicyWeights, save_policy

weights = PolicyWeights(SLOTS, w=mean[:3], b=float(mean[3]), obs_scale=SCALE)
path = save_policy(Path(tempfile.mkdtemp()) / "cem-policy.npz", weights)
for controller in (f"policy:file={path}", "constant:voltage=0", "skyhook"):
    r = simulate(
        controller=controller,
        sensors="car",
        seed=TEST_SEEDS[0],
        **{k: v for k, v in OPTIONS.items() if k != "w_travel"},
    )
    print(f"{controller.split(':')[0]:9s} rms_body_acc_wk {r.metrics['rms_body_acc_wk']:.3f} m/s^2")
