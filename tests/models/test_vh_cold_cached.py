"""A spencer-vh damper (and a Spencer one, and the model-based laws) give the same bits
compiled in the process and loaded from the cache.

The kernels select the voltage-dependent hysteresis shape when they are compiled, from the
type of the packed damper (:mod:`semiactive.models.kernels`).  An earlier formulation (the vh
terms inlined into ``spencer_rates`` at the numba level) gave results that differed in the
last bits (1e-14 relative) between a process that compiled the kernels and one that loaded
them from numba's on-disk cache.  This test runs the same short closed-loop run (skyhook,
the ``car`` sensor set, so the estimator's damper model runs too, and the damper bench) in
a fresh subprocess with an EMPTY cache directory (cold compile) and again in a second
subprocess with the cache it filled (cached), and compares the bits.
"""

from __future__ import annotations

import json
import subprocess
import sys

SCRIPT = r"""
import hashlib, json
import numpy as np
from semiactive import simulate
from semiactive.models.damper import SpencerDamper
from semiactive.simulation.damper_bench import simulate_damper

# A spencer-vh damper (an earlier fit on ransim_u): every vh slope non-zero, n non-integer.
d = SpencerDamper(
    c0a=2164.191448, c0b=3.647615026, k0=1569.078636, c1a=19841.21367, c1b=4801.28834,
    k1=28.35057718, x0=4.715500676, alpha_a=3905.578804, alpha_b=47146.46188,
    gamma=3393263.51, beta=99122635.23, A=301.0, n=3.152240027, eta=113.1888515, v_max=2.25,
    m_e=1.635147682, v_c=2.22117625, q=0.7369091492, gamma_b=67655220.41,
    beta_b=-39927062.61, A_b=-105.7928704, name="vh")
assert d.model == "spencer-vh"

def h(*arrays):
    return hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)).hexdigest()

r = simulate(damper=d, controller="skyhook", road="iso8608:class=C,speed=20", duration=1.0,
             seed=1, sensors="car")
out = {"simulate": h(*(r[c] for c in ("body_acc", "damper_force", "voltage", "damper_z",
                                      "est_body_vel")))}
t = np.arange(2000) * 1e-3
w = 2 * np.pi * 3.0
v = np.where(t < 1.0, 1.5, 0.3)
out["damper_bench"] = h(simulate_damper(d, t, 0.01 * np.sin(w * t), 0.01 * w * np.cos(w * t), v))
# A Spencer damper too: its integration step is compiled with numpy's error model, the vh
# one with Python's (models.kernels.ros2_select), and both must reproduce from the cache.
r = simulate(damper="paper", controller="skyhook", road="iso8608:class=C,speed=20",
             duration=1.0, seed=1, sensors="car")
out["simulate_paper"] = h(*(r[c] for c in ("body_acc", "damper_force", "voltage", "damper_z",
                                            "est_body_vel")))
# The model-based laws (inverse damper model, damper observer, the LQ design's linear car):
# with fast-math they gave other last bits cold than cached (models.kernels.FASTMATH).
for spec in ("clipped-lq", "skyhook:mode=continuous"):
    r = simulate(damper="paper", controller=spec, road="iso8608:class=C,speed=20",
                 duration=1.0, seed=1, sensors="car")
    out[spec] = h(*(r[c] for c in ("body_acc", "damper_force", "voltage", "est_body_vel")))
print("RESULT " + json.dumps(out))
"""


def _run(env: dict[str, str]) -> dict[str, str]:
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True,
                       timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    line = next(x for x in p.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT ") :])


def test_vh_damper_cold_compile_equals_cached_run(tmp_path, fresh_cache_env):
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    # SEMIACTIVE_COMPILE_AHEAD=0: the cold run compiles everything itself (no helper process
    # that would write part of the cache), so "cold" is a compile in this very process.
    env = fresh_cache_env(cache, SEMIACTIVE_COMPILE_AHEAD="0")
    cold = _run(env)
    assert any(cache.rglob("*.nbi")), "the cold run wrote no numba cache"
    cached = _run(env)
    assert cold == cached
