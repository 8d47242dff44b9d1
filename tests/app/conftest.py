"""Fixtures of the panel tests: a browserless NiceGUI user, a live server on loopback."""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest
import pytest_asyncio

pytest.importorskip("nicegui", reason="the panel needs nicegui (pip install '.[panel]')")

from nicegui.testing.user import User  # noqa: E402
from nicegui.testing.user_simulation import user_simulation  # noqa: E402
from panel_helpers import LiveServer  # noqa: E402

MAIN = Path(__file__).with_name("panel_main.py")


@pytest_asyncio.fixture
async def user(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> AsyncIterator[User]:
    """A simulated browser on the panel (no network, no browser)."""
    monkeypatch.setenv("SEMIACTIVE_PANEL_RESULTS", str(tmp_path / "results"))
    async with user_simulation(main_file=MAIN) as u:
        yield u


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A panel served on loopback for this module's tests."""
    s = LiveServer(tmp_path_factory.mktemp("panel") / "results")
    yield s
    s.close()
