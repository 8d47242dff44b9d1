"""Main file of the NiceGUI ``user`` fixture: the panel on the folder $SEMIACTIVE_PANEL_RESULTS."""

import os
from pathlib import Path

from nicegui import ui

from semiactive.app.server import build

build(Path(os.environ["SEMIACTIVE_PANEL_RESULTS"]))
ui.run(reload=False, show=False, storage_secret=None)
