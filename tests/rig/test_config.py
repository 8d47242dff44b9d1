"""Rig TOML: the shipped example, validation errors, init."""

import pytest

from semiactive.base.errors import ConfigError
from semiactive.rig.config import PAPER_RIG_TOML, RigConfig


def test_paper_rig_loads_with_table5_values():
    cfg = RigConfig.load("paper-rig")
    v = cfg.vehicle
    assert (v.ms, v.mu, v.ks, v.kt, v.cs) == (150.0, 73.0, 20_750.0, 150_000.0, 635.0)
    assert cfg.loop_rate == 1000.0 and cfg.period == pytest.approx(1e-3)
    assert cfg.stroke_max - cfg.stroke_min == pytest.approx(0.074)  # RD-8041-1 stroke
    assert (cfg.driver.command_min, cfg.driver.command_max, cfg.driver.current_max) == (
        0.0,
        5.0,
        2.0,
    )
    assert cfg.channel("body_acc").ai == 0 and cfg.channel("damper_force") is None
    assert cfg.channel("susp_travel").to_physical(
        cfg.channel("susp_travel").to_volts(0.01)
    ) == pytest.approx(0.01)


@pytest.mark.parametrize("old, new, field", [
    ("loop_rate = 1000.0", "loop_rate = -1.0", "rig.loop_rate"),
    ("scale = 5.0 ", "scale = 0.0 ", "channels.body_acc.scale"),
    ("ai = 1\n", "ai = 0\n", "channels.ai"),
    ("ai = 1\n", "ai = 9\n", "channels.wheel_acc.ai"),
    ("hold_ticks = 5", "hold_ticks = 2.5", "safety.hold_ticks"),
    ("watchdog = 0.02", "watchdog = 5.0", "safety.watchdog"),
    ('kind = "kalman"', 'kind = "magic"', "estimator.kind"),
    ("tau_fill = 0.03", "tau_fill = 0", "shaker.tau_fill"),
    ("command_max = 5.0", "command_max = -1.0", "driver.command_max"),
    ("[daq]", "[daq]\nbogus = 1", "daq.bogus"),
    ('preset = "paper-rig"', 'preset = "nope"', "vehicle"),
])  # fmt: skip
def test_bad_values_raise_one_line_errors(old, new, field):
    assert old in PAPER_RIG_TOML
    with pytest.raises(ConfigError) as exc:
        RigConfig.from_toml_text(PAPER_RIG_TOML.replace(old, new, 1))
    assert exc.value.field == field
    assert "\n" not in str(exc.value)


def test_missing_required_channel():
    text = PAPER_RIG_TOML.replace("[channels.wheel_acc]", "[channels.damper_force]")
    with pytest.raises(ConfigError, match="channels.wheel_acc"):
        RigConfig.from_toml_text(text)


def test_file_and_values(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text(
        PAPER_RIG_TOML.replace(
            'preset = "paper-rig"', "ms = 100.0\nmu = 50.0\nks = 1e4\nkt = 1e5\ncs = 500.0", 1
        )
    )
    cfg = RigConfig.load(p)
    assert cfg.vehicle.ms == 100.0 and cfg.source == str(p)
    with pytest.raises(ConfigError, match="rig"):
        RigConfig.load(tmp_path / "missing.toml")
