"""The safety state machine: documented transitions only."""

import pytest

from semiactive.base.errors import ConfigError
from semiactive.rig.runtime import TRANSITIONS, State, StateMachine


def test_nominal_sequence():
    sm = StateMachine()
    for ev, st in (("arm", State.ARMED), ("start", State.RUNNING), ("stop", State.STOPPING),
                   ("done", State.IDLE)):  # fmt: skip
        assert sm.fire(ev) == st
    assert sm.outputs_safe
    assert [h[1] for h in sm.history] == ["arm", "start", "stop", "done"]


def test_fault_and_reset():
    sm = StateMachine()
    sm.fire("arm")
    sm.fire("start")
    assert not sm.outputs_safe
    assert sm.fire("fault") == State.FAULT and sm.outputs_safe
    with pytest.raises(ConfigError, match="FAULT"):
        sm.fire("start")
    assert sm.fire("reset") == State.IDLE


@pytest.mark.parametrize("state", list(State))
def test_estop_from_every_state(state):
    sm = StateMachine()
    sm.state = state
    assert sm.fire("estop") == State.ESTOP


def test_every_unlisted_pair_is_refused():
    events = {e for _, e in TRANSITIONS} | {"bogus"}
    for st in State:
        for ev in events:
            sm = StateMachine()
            sm.state = st
            if (st, ev) in TRANSITIONS:
                assert sm.fire(ev) == TRANSITIONS[(st, ev)]
            else:
                with pytest.raises(ConfigError):
                    sm.fire(ev)


def test_only_running_drives_outputs():
    for st in State:
        sm = StateMachine()
        sm.state = st
        assert sm.outputs_safe == (st != State.RUNNING)
