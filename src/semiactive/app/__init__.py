"""The browser control panel (``semiactive panel``): NiceGUI page and HTTP API.

Nothing here simulates or controls: every run is a :class:`~semiactive.simulation.SimulationConfig`
handed to :func:`semiactive.simulation.run` (the CLI's run function) in a worker thread, with
its ``progress`` callback feeding decimated telemetry to the page.  Modules:

* :mod:`semiactive.app.paths` -- output names confined to the results folder, uploads.
* :mod:`semiactive.app.options` -- choices derived from the registries (controllers, presets).
* :mod:`semiactive.app.runs` -- run requests, the run queue, backends, telemetry.
* :mod:`semiactive.app.api` -- ``/api/runs`` (documented in ``docs/guide/panel.md``).
* :mod:`semiactive.app.security` -- loopback by default, token on every request otherwise.
* :mod:`semiactive.app.page` -- the page; :mod:`semiactive.app.server` -- assembly and serving.
"""
