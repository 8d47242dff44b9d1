"""Test-rig runtime, virtual rig and their backends (``semiactive rig ...``).

* :mod:`semiactive.rig.config` -- the rig TOML (:class:`~semiactive.rig.config.RigConfig`,
  the shipped ``paper-rig`` example).
* :mod:`semiactive.rig.protocol` -- the binary UDP protocol (``docs/rig-protocol.md``).
* :mod:`semiactive.rig.runtime` -- the fixed-period control loop, the safety state machine
  and :func:`~semiactive.rig.runtime.run_rig`.
* :mod:`semiactive.rig.virtual` and :mod:`semiactive.rig.plant` -- the virtual rig process
  and its compiled physics (pneumatic shaker, current driver, the simulation's quarter car).
* :mod:`semiactive.rig.backends`, :mod:`semiactive.rig.nidaqmx_backend` -- UDP endpoints,
  replay, NI-DAQmx.
* :mod:`semiactive.rig.recording` -- crash-safe recording and its conversion to results.
* :mod:`semiactive.rig.report`, :mod:`semiactive.benchmarks.rig` -- Table 9 beside ``simulate``;
  loop timing.
* :mod:`semiactive.rig.sensing_adapter` -- the one place the rig uses
  :mod:`semiactive.sensing`.

Example::

    from semiactive.rig.backends import UdpBackend
    from semiactive.rig.config import PAPER_RIG_TOML, RigConfig
    from semiactive.rig.runtime import run_rig

    cfg = RigConfig.load("paper-rig")
    run = run_rig(cfg, UdpBackend(spawn=True, rig_toml=PAPER_RIG_TOML),
                  controller="fuzzy-de-pid", disturbance="sine:frequency=2", duration=10)
    print(run.metrics["rms_body_acc"], run.loop.period_error_us)
"""
