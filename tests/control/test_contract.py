"""One contract for every built-in controller (the Gymnasium-style checker).

For each registered controller: the Python path (the controller stepped from the
interpreter, as a rig runtime would) gives the same voltages as the compiled loop; voltages
stay within [0, v_max]; runs are bounded on harsh roads; results are deterministic.
"""

import numpy as np
import pytest

from semiactive.control import PythonController, parse_controller
from semiactive.control.registry import EXAMPLE_SPECS
from semiactive.simulation import simulate

# Fuzzy-DE-PID's default stops on generation counts (no clock): deterministic and
# path-independent.
CONTROLLERS = [
    "constant:voltage=1.2",
    "skyhook",
    "skyhook:mode=continuous",
    "groundhook",
    "hybrid:alpha=0.5,mode=continuous",
    "pid",
    "pid:mode=direct",
    "fuzzy-pid",
    "fuzzy-pid:mode=direct",
    "fuzzy-de-pid",
    "skyhook:mode=continuous,lag=false",
    "add",
    "add:mode=force",
    "sh-add",
    "sh-add:sensors=1,mode=force",
    EXAMPLE_SPECS["policy"],
]
HARSH_ROADS = [
    "sine:amplitude=0.12,frequency=2",
    "iso8608:class=D,speed=20",
    "bump:height=0.1,length=2,speed=10",
    "random:amplitude=0.09",
]


class Adapter(PythonController):
    """Runs a built-in controller through the Python path."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.log_names = inner.log_names

    def setup(self, ctx):
        self.inner.setup(ctx)

    def reset(self, seed=None):
        self.inner.reset(seed)

    def step(self, m):
        return self.inner.step(m)

    def log(self):
        return self.inner.log()


@pytest.mark.parametrize("spec", CONTROLLERS)
def test_python_path_equals_compiled_loop(spec):
    kw = dict(damper="paper", road="sine:amplitude=0.08,frequency=2", duration=1.0, seed=3)
    a = simulate(controller=spec, **kw)
    b = simulate(controller=Adapter(parse_controller(spec)), **kw)
    np.testing.assert_array_equal(a["voltage"], b["voltage"])
    np.testing.assert_array_equal(a["body_acc"], b["body_acc"])


@pytest.mark.parametrize("road", HARSH_ROADS)
@pytest.mark.parametrize("spec", CONTROLLERS)
def test_bounded_and_saturated_on_harsh_roads(spec, road):
    r = simulate(controller=spec, damper="paper", road=road, duration=2.0, seed=1)
    v = r["voltage"]
    assert v.min() >= 0.0 and v.max() <= 2.25
    for col in ("body_disp", "susp_travel", "damper_force"):
        assert np.all(np.isfinite(r[col]))
    assert np.max(np.abs(r["body_disp"])) < 1.0


def test_file_road_smoke(tmp_path):
    t = np.linspace(0, 3, 301)
    p = tmp_path / "road.csv"
    np.savetxt(p, np.column_stack([t, 0.02 * np.sign(np.sin(2 * np.pi * t))]), delimiter=",",
               header="t,road", comments="")  # fmt: skip
    for spec in CONTROLLERS:
        r = simulate(controller=spec, damper="paper", road=f"file:{p}", duration=2.0)
        assert np.all(np.isfinite(r["body_acc"]))
