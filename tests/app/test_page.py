"""The page, through NiceGUI's browserless user fixture."""

from __future__ import annotations

import asyncio
import json

import pytest

from semiactive.app.options import controller_options

pytestmark = pytest.mark.asyncio


async def _wait_for(user, marker: str, timeout: float = 30.0):
    for _ in range(int(timeout / 0.1)):
        found = user.find(marker=marker).elements if _has(user, marker) else set()
        if found:
            return found
        await asyncio.sleep(0.1)
    raise AssertionError(f"{marker} not shown")


def _has(user, marker: str) -> bool:
    try:
        return bool(user.find(marker=marker).elements)
    except AssertionError:
        return False


async def test_page_offers_every_registered_controller(user):
    await user.open("/")
    await user.should_see("Controller")
    sel = next(iter(user.find(marker="controller").elements))
    assert list(sel.options) == list(controller_options())


async def test_options_follow_the_controller(user):
    await user.open("/")
    user.find(marker="controller").elements.pop().set_value("pid")
    await user.should_see(marker="opt-kp")
    el = next(iter(user.find(marker="opt-kp").elements))
    assert "[N/m]" in el.props["label"]


async def test_bad_input_shows_the_cli_message(user):
    await user.open("/")
    user.find(marker="duration").elements.pop().set_value("-3")
    user.find(marker="run").click()
    await user.should_see("duration: value -3.0 is invalid; valid: > 0 [s]")


async def test_run_from_the_page_shows_metrics(user):
    await user.open("/")
    user.find(marker="duration").elements.pop().set_value("2")
    user.find(marker="settle").elements.pop().set_value("0.5")
    user.find(marker="out").elements.pop().set_value("ui-run")
    user.find(marker="run").click()
    found = await _wait_for(user, "metrics-json", timeout=60)
    shown = json.loads(next(iter(found)).text)
    assert shown["comfort"] and shown["rms_body_acc"] > 0


SWEEP = """\
[base]
vehicle = "paper-sim"
damper = "paper"
road = "iso8608:class=C,speed=20"
duration = 1.5
settle = 0.25

[grid]
controller = ["passive", "skyhook"]
"""


async def test_sweep_bad_study_shows_the_cli_message(user):
    await user.open("/")
    user.find(marker="sweep-text").elements.pop().set_value(SWEEP.replace('"skyhook"', '"nope"'))
    user.find(marker="sweep-start").click()
    await user.should_see("unknown controller 'nope'")


async def test_sweep_from_the_study_view_shows_progress_and_links_its_rows(user):
    await user.open("/")
    # the study file list offers the built-in example, loaded into the editor
    pick = next(iter(user.find(marker="sweep-file").elements))
    assert any(o.startswith("example") for o in pick.options)
    user.find(marker="sweep-text").elements.pop().set_value(SWEEP)
    user.find(marker="sweep-name").elements.pop().set_value("ui-sweep")
    user.find(marker="sweep-start").click()
    found = await _wait_for(user, "sweep-result", timeout=180)
    link = next(iter(found))
    assert link.props["href"] == "/api/files/ui-sweep/runs.parquet"
    status = next(iter(user.find(marker="sweep-status").elements)).text
    assert status == "done · 2/2 runs"
