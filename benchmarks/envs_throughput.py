"""Throughput of the vector environment: car-steps per second for many cars.

``gymnasium.make_vec("semiactive/QuarterCar-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` with random actions drawn by numpy each step
(``Generator.uniform(-1, 1, (N, 1))``, included in the time, as an agent's call would be).
Two figures per sensor set:

* ``steady``: steps inside one episode (no autoreset): the compiled batch step alone;
* ``with resets``: several whole episodes, each car synthesising its road at every
  autoreset (the default road: ISO 8608 class C, 20 m/s, filter method, about 1 ms per car
  and episode).

The machine's load average (``os.getloadavg``) is printed before and after: measure when it
is low (the figures scale with the free cores).  The issue's target: >= 1,000,000
car-steps/s for 1000 cars with ``ideal`` sensors on 2 cores.

    python benchmarks/envs_throughput.py                    # 1000 cars, ideal and car
    python benchmarks/envs_throughput.py --num-envs 100 --sensors car
    python benchmarks/envs_throughput.py --json
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numba
import numpy as np


def measure(num_envs: int, sensors: str, steps: int, episodes: int, duration: float) -> dict:
    """Car-steps/s of ``steps`` steady steps and of ``episodes`` whole episodes."""
    import gymnasium as gym

    import semiactive.envs  # noqa: F401 - registers the environments

    envs = gym.make_vec("semiactive/QuarterCar-v0", num_envs=num_envs, sensors=sensors,
                        duration=duration, vectorization_mode="vector_entry_point")  # fmt: skip
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    envs.step(rng.uniform(-1.0, 1.0, (num_envs, 1)))  # compiled (or loaded from the cache)
    n_ep = int(round(duration * envs.unwrapped.config.control_rate))
    steady = min(steps, n_ep - 2)
    envs.reset(seed=1)
    t0 = time.perf_counter()
    for _ in range(steady):
        envs.step(rng.uniform(-1.0, 1.0, (num_envs, 1)))
    t_steady = time.perf_counter() - t0
    envs.reset(seed=2)
    total = episodes * (n_ep + 1)  # n_ep steps and the reset step of each episode
    t0 = time.perf_counter()
    for _ in range(total):
        envs.step(rng.uniform(-1.0, 1.0, (num_envs, 1)))
    t_total = time.perf_counter() - t0
    envs.close()
    return {
        "num_envs": num_envs,
        "sensors": sensors,
        "steady_steps": steady,
        "steady_car_steps_per_s": num_envs * steady / t_steady,
        "episodes": episodes,
        "episode_steps": n_ep,
        "with_resets_car_steps_per_s": num_envs * total / t_total,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=1000)
    p.add_argument("--sensors", action="append", help="sensor sets (default: ideal, car)")
    p.add_argument("--steps", type=int, default=3000, help="steady steps (within an episode)")
    p.add_argument("--episodes", type=int, default=2, help="whole episodes with resets")
    p.add_argument("--duration", type=float, default=5.0, help="episode length [s]")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    load0 = os.getloadavg()
    rows = [measure(a.num_envs, s, a.steps, a.episodes, a.duration)
            for s in (a.sensors or ["ideal", "car"])]  # fmt: skip
    load1 = os.getloadavg()
    meta = {
        "threads": numba.get_num_threads(),
        "threading_layer": numba.threading_layer(),
        "cpus": os.cpu_count(),
        "load_before": load0,
        "load_after": load1,
    }
    if a.json:
        print(json.dumps({"machine": meta, "rows": rows}, indent=1))
        return
    print(f"numba threads {meta['threads']} ({meta['threading_layer']}), {meta['cpus']} CPUs; "
          f"load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
          f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")  # fmt: skip
    for r in rows:
        print(f"{r['num_envs']} cars, sensors {r['sensors']:6s}: "
              f"steady {r['steady_car_steps_per_s']:,.0f} car-steps/s "
              f"({r['steady_steps']} steps); with resets "
              f"{r['with_resets_car_steps_per_s']:,.0f} car-steps/s "
              f"({r['episodes']} episodes of {r['episode_steps']} steps)")  # fmt: skip


if __name__ == "__main__":
    main()
