"""Named layouts of the packed control vectors: packing, reading and the kernels agree."""

import numpy as np
import pytest

from semiactive.base.layout import names, unpack, widths
from semiactive.control import parse_controller
from semiactive.control.base import ControlContext
from semiactive.control.classical import ConstantFp
from semiactive.control.fuzzy_de_pid import DeFp, DeIp, DeState, RolloutData
from semiactive.control.fuzzy_pid import FisHdr, FuzzyFp, FuzzyIp, flatten_fis
from semiactive.control.laws import HybridFp, yield_force_gain
from semiactive.control.pid import PidFp, PidState
from semiactive.models import QuarterCar, SpencerDamper

DAMPER = SpencerDamper.preset("paper")
CTX = ControlContext(QuarterCar.preset("paper-sim"), DAMPER, 1e-3, 2.25, seed=3,
                     parallel_damping=150.0)  # fmt: skip


def _packed(spec):
    c = parse_controller(spec)
    c.setup(CTX)
    return c, *c.packed_arrays()


def test_layouts_are_contiguous_and_sized():
    for lay in (ConstantFp, HybridFp, PidFp, PidState, FisHdr, FuzzyFp, FuzzyIp, DeFp, DeIp,
                DeState, RolloutData):  # fmt: skip
        offsets = [getattr(lay, n) for n in names(lay)]
        w = widths(lay)
        assert offsets[0] == 0
        for a, b, n in zip(offsets, offsets[1:], names(lay), strict=False):
            assert b - a == w[n]
        assert lay.size == sum(w.values())


def test_pid_and_hybrid_vectors_read_back_by_name():
    c, fp, ip, st = _packed("pid:kp=1000,ki=20,kd=300,tf=0.02,i_limit=77,mode=direct")
    d = unpack(PidFp, fp)
    assert d == {"kp": 1000.0, "ki": 20.0, "kd": 300.0, "tf": 0.02, "i_limit": 77.0,
                 "f_gain": yield_force_gain(DAMPER), "v_max": 2.25, "direct": 1.0,
                 "dt": 1e-3}  # fmt: skip
    assert st.size == PidState.size
    _, fp, _, _ = _packed("hybrid:alpha=0.3,mode=continuous,c_sky=100,c_gnd=200,f_gain=345")
    assert unpack(HybridFp, fp) == pytest.approx({"alpha": 0.3, "c_sky": 100.0, "c_gnd": 200.0,
        "f_gain": 345.0, "v_max": 2.25, "continuous": 1.0})  # fmt: skip
    _, fp, _, _ = _packed("constant:voltage=1.5")
    assert unpack(ConstantFp, fp) == {"voltage": 1.5}


@pytest.mark.parametrize("spec", ["fuzzy-pid:kp_max=123", "fuzzy-de-pid:kp_max=123,pop=9"])
def test_fuzzy_vectors_locate_the_fuzzy_system_by_offsets(spec):
    c, fp, ip, st = _packed(spec)
    f = unpack(FuzzyFp, fp)
    np.testing.assert_array_equal(f["kp_range"], [0.0, 123.0])
    hdr = unpack(FuzzyIp, ip)
    ffis, ifis = flatten_fis(c.fis)
    np.testing.assert_array_equal(fp[hdr["fis_f"] : hdr["fis_f"] + ffis.size], ffis)
    np.testing.assert_array_equal(ip[hdr["fis_i"] : hdr["fis_i"] + ifis.size], ifis)
    assert fp.size == hdr["fis_f"] + ffis.size and ip.size == hdr["fis_i"] + ifis.size


def test_fuzzy_de_pid_blocks():
    c, fp, ip, st = _packed("fuzzy-de-pid:pop=9,max_gen=4,every=2,f=0.3,cr=0.7,obs_gain=0.25")
    d = unpack(DeFp, fp)
    assert (d["F"], d["CR"], d["budget"], d["obs_gain"], d["c_par"]) == (0.3, 0.7, 0.0, 0.25,
                                                                         150.0)  # fmt: skip
    assert d["z_max"] == DAMPER.z_max
    i = unpack(DeIp, ip)
    assert (i["pop"], i["max_gen"], i["every"]) == (9, 4, 2)
    assert i["work"] == DeState.size and i["data"] == DeState.size + 4 * 9
    data = unpack(RolloutData, c.rollout_data(st))
    # The damper slot holds a DamperVh; a DamperDp damper fills its front (vh flag 0).
    np.testing.assert_array_equal(data["dp"][: DAMPER.packed().size], DAMPER.packed())
    assert not data["dp"][DAMPER.packed().size :].any() and data["vh"] == 0.0
    assert data["vp"][4] == 150.0  # the model's parallel damping (pack_vehicle's c_visc)
    assert (data["dt"], data["nh"], data["msub"]) == (1e-3, 50, 1)
    s = unpack(DeState, st)
    np.testing.assert_array_equal(s["lo"], [0.0, 0.0, 0.0])
    assert st.size == i["data"] + RolloutData.size  # no preview road


def test_padding_at_the_end_is_inert():
    """A batch pads vectors with zeros; every field is read from the front."""
    from semiactive.control.dispatch import controller_step
    from semiactive.control.measurements import N_MEAS

    c, fp, ip, st = _packed("fuzzy-de-pid:pop=8,max_gen=2")
    m = np.zeros(N_MEAS)
    m[1], m[7] = 0.01, 0.005
    pad = (np.concatenate([fp, np.zeros(50)]), np.concatenate([ip, np.zeros(50, np.int64)]),
           np.concatenate([st, np.zeros(50)]))  # fmt: skip
    a = controller_step(c.kind, fp, ip, st.copy(), m, np.zeros(8))
    b = controller_step(c.kind, *pad, m, np.zeros(8))
    assert a == b
