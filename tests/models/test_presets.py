"""Presets equal the literature values, converted to SI once; validation errors."""

import math

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.models import DAMPER_PRESETS, PARAM_NAMES, QuarterCar, SpencerDamper
from semiactive.models.damper import CORE_NAMES, DamperDp

# REFERENCE section 2, SI column by column.
REFERENCE_SI = {
    "spencer1997": [
        2100,
        350,
        4690,
        28300,
        295,
        500,
        0.143,
        14000,
        69500,
        3.63e6,
        3.63e6,
        301,
        2,
        190,
        2.25,
    ],
    "paper": [
        2100,
        350,
        1400,
        28300,
        295,
        540,
        0.189,
        14000,
        69500,
        2.0e6,
        2.0e6,
        207,
        2,
        90,
        2.25,
    ],
    "vehicle-scale": [
        784,
        1803,
        3610,
        14649,
        34622,
        840,
        0.0245,
        12441,
        38430,
        136320,
        2059020,
        58,
        2,
        190,
        2.25,
    ],
}


@pytest.mark.parametrize("name", sorted(REFERENCE_SI))
def test_damper_presets_match_reference_table(name):
    d = SpencerDamper.preset(name)
    np.testing.assert_allclose(d.packed()[: len(CORE_NAMES)], REFERENCE_SI[name], rtol=1e-12)
    assert [*CORE_NAMES] == [*DAMPER_PRESETS[name]]
    # Literature presets are Spencer's model: the extensions at their no-op values.
    assert (d.m_e, d.q, d.sensor_delay, d.model) == (0.0, 0.0, 0.0, "spencer")
    # Packed in the DamperDp layout (the voltage-independent code); every parameter is
    # one of PARAM_NAMES (the DamperVh layout adds the three vh slopes).
    assert d.layout is DamperDp and d.packed().size == DamperDp.size == len(PARAM_NAMES) - 3


def test_vehicle_presets_match_paper_tables():
    sim = QuarterCar.preset("paper-sim")
    assert (sim.ms, sim.mu, sim.ks, sim.kt, sim.cs) == (290, 60, 16200, 191000, 2500)
    rig = QuarterCar.preset("paper-rig")
    assert (rig.ms, rig.mu, rig.ks, rig.kt, rig.cs) == (150, 73, 20750, 150000, 635)
    # REFERENCE section 1: body about 1.1 Hz, wheel hop about 9 Hz.
    assert sim.body_frequency == pytest.approx(1.1, abs=0.1)
    assert sim.wheel_frequency == pytest.approx(9.0, abs=0.5)


def test_z_max_bound():
    d = SpencerDamper.preset("spencer1997")
    assert d.z_max == pytest.approx(math.sqrt(301 / 7.26e6))


@pytest.mark.parametrize(
    "field,value", [("ms", -1.0), ("kt", float("nan")), ("ks", 0.0), ("cs", -5.0)]
)
def test_vehicle_rejects_bad_values(field, value):
    kw = dict(ms=290.0, mu=60.0, ks=16200.0, kt=191000.0, cs=2500.0)
    kw[field] = value
    with pytest.raises(ConfigError, match=rf"vehicle\.{field}: value .* valid"):
        QuarterCar(**kw)


def test_unknown_presets_and_keys(tmp_path):
    with pytest.raises(ConfigError, match="vehicle: value 'nope'.*paper-sim"):
        QuarterCar.preset("nope")
    with pytest.raises(ConfigError, match="damper: value 'nope'.*spencer1997"):
        SpencerDamper.preset("nope")
    p = tmp_path / "car.toml"
    p.write_text("ms = 290\nmu = 60\nks = 16200\nkt = 191000\ncs = 2500\nfoo = 1\n")
    with pytest.raises(ConfigError, match=r"vehicle\.foo"):
        QuarterCar.from_toml(p)
    p.write_text("ms = 290\nmu = 60\nks = 16200\nkt = 191000\n")
    with pytest.raises(ConfigError, match=r"vehicle\.cs"):
        QuarterCar.from_toml(p)


def test_damper_toml_round_trip_and_errors(tmp_path):
    import tomli_w

    d = SpencerDamper.preset("paper")
    data = {k: getattr(d, k) for k in PARAM_NAMES}
    p = tmp_path / "d.toml"
    p.write_text(tomli_w.dumps({"damper": data, "metadata": {"source": "test"}}))
    d2 = SpencerDamper.from_toml(p)
    np.testing.assert_array_equal(d2.packed(), d.packed())
    data["gamma"] = -1.0
    p.write_text(tomli_w.dumps(data))
    with pytest.raises(ConfigError, match=r"damper\.gamma: value -1\.0"):
        SpencerDamper.from_toml(p)
    with pytest.raises(ConfigError, match="damper"):
        SpencerDamper.from_toml(tmp_path / "missing.toml")


def test_derived_values_are_not_stored():
    d = SpencerDamper.preset("spencer1997")
    d2 = d.replace(A=400.0)
    assert d2.z_max > d.z_max
    assert d2.relaxation_rate(1.0) == pytest.approx(400 * d.alpha(1.0) / (d.c0(1.0) + d.c1(1.0)))


def test_voltage_dependent_hysteresis_bounds_and_errors():
    d = SpencerDamper.preset("spencer1997")
    vh = d.replace(gamma_b=d.gamma / d.v_max, A_b=-d.A / (2 * d.v_max))  # gamma x2, A / 2
    assert vh.model == "spencer-vh"
    assert vh.hysteresis(vh.v_max) == pytest.approx((2 * d.gamma, d.beta, d.A / 2))
    # z_max is the larger of the bounds at the ends of [0, v_max]; at u = 0 it is Spencer's.
    assert vh.z_bound(0.0) == pytest.approx(d.z_max)
    assert vh.z_bound(vh.v_max) == pytest.approx(math.sqrt(d.A / 2 / (3 * d.gamma)))
    assert vh.z_max == pytest.approx(d.z_max)
    assert vh.relaxation_rate(vh.v_max) == pytest.approx(d.relaxation_rate(d.v_max) / 2)
    for field, value in (("gamma_b", -2 * d.gamma / d.v_max), ("beta_b", -2 * d.beta / d.v_max),
                         ("A_b", -d.A / d.v_max), ("A_b", float("nan"))):  # fmt: skip
        with pytest.raises(ConfigError, match=rf"damper\.{field}: value"):
            d.replace(**{field: value})


def test_wide_range_is_the_paper_set_with_a_low_field_off_force():
    from semiactive.models.inverse import force_bounds

    p, w = SpencerDamper.preset("paper"), SpencerDamper.preset("wide-range")
    assert w == p.replace(c0a=0.4 * p.c0a, alpha_a=0.4 * p.alpha_a, name="wide-range")
    lo, hi = force_bounds(0.0, 0.1, 0.0, w.z_max, w.packed())
    lo_p, hi_p = force_bounds(0.0, 0.1, 0.0, p.z_max, p.packed())
    # The documented dynamic range at 0.1 m/s: about 10 (paper: 4.8), 0 V below cs = 2500.
    assert 9.5 < hi / lo < 11.0 and 4.5 < hi_p / lo_p < 5.0
    assert lo / 0.1 < 2500.0 < lo_p / 0.1 * 1.2
