"""CRTK's state machine of one arm: every transition, and what each state refuses."""

from __future__ import annotations

import pytest

from raven_bridge.robot.crtk_state import COMMANDS, Action, ArmState, State


def _arm(state: State, homed: bool = True) -> ArmState:
    arm = ArmState(ready=True)
    arm.state, arm.homed = state, homed
    return arm


def test_a_crtk_arm_starts_disabled_and_not_homed_unless_ready():
    arm = ArmState()
    assert (arm.state, arm.homed) == (State.DISABLED, False)
    assert "DISABLED" in arm.motion_refusal()
    ready = ArmState(ready=True)
    assert (ready.state, ready.homed, ready.motion_refusal()) == (State.ENABLED, True, "")


def test_enable_then_home_is_the_way_to_motion():
    arm = ArmState()
    assert arm.command("home").ok is False  # home needs ENABLED
    assert arm.command("enable").ok
    assert arm.motion_refusal() == "the arm is not homed; send home"
    result = arm.command("home")
    assert result.ok and result.action is Action.HOME
    assert arm.motion_refusal() == "the arm is homing"
    arm.homing_ended(success=True)
    assert arm.homed and arm.motion_refusal() == ""


def test_a_home_move_that_fails_leaves_the_arm_unhomed():
    arm = _arm(State.ENABLED, homed=False)
    arm.command("home")
    arm.homing_ended(success=False)
    assert not arm.homed and not arm.homing


# (state, command) -> (accepted, state after, action)
TRANSITIONS = {
    (State.DISABLED, "enable"): (True, State.ENABLED, Action.NONE),
    (State.DISABLED, "disable"): (True, State.DISABLED, Action.STOP),
    (State.DISABLED, "home"): (False, State.DISABLED, Action.NONE),
    (State.DISABLED, "unhome"): (True, State.DISABLED, Action.NONE),
    (State.DISABLED, "pause"): (False, State.DISABLED, Action.NONE),
    (State.DISABLED, "resume"): (False, State.DISABLED, Action.NONE),
    (State.ENABLED, "enable"): (True, State.ENABLED, Action.NONE),
    (State.ENABLED, "disable"): (True, State.DISABLED, Action.STOP),
    (State.ENABLED, "home"): (True, State.ENABLED, Action.HOME),
    (State.ENABLED, "unhome"): (True, State.ENABLED, Action.NONE),
    (State.ENABLED, "pause"): (True, State.PAUSED, Action.STOP),
    (State.ENABLED, "resume"): (False, State.ENABLED, Action.NONE),
    (State.PAUSED, "enable"): (False, State.PAUSED, Action.NONE),
    (State.PAUSED, "disable"): (True, State.DISABLED, Action.STOP),
    (State.PAUSED, "home"): (False, State.PAUSED, Action.NONE),
    (State.PAUSED, "unhome"): (True, State.PAUSED, Action.NONE),
    (State.PAUSED, "pause"): (False, State.PAUSED, Action.NONE),
    (State.PAUSED, "resume"): (True, State.ENABLED, Action.NONE),
    **{(State.FAULT, word): (False, State.FAULT, Action.NONE) for word in COMMANDS},
}


@pytest.mark.parametrize(("state", "word"), list(TRANSITIONS))
def test_every_transition(state: State, word: str):
    accepted, after, action = TRANSITIONS[(state, word)]
    arm = _arm(state)
    result = arm.command(word)
    assert (result.ok, arm.state, result.action) == (accepted, after, action), result.reason
    if not accepted:
        assert word in result.reason and state.value in result.reason
    assert arm.homed is (word != "unhome" or not accepted)


def test_an_unknown_word_changes_nothing_and_names_the_accepted_ones():
    arm = _arm(State.ENABLED)
    result = arm.command("Enable")
    assert not result.ok and arm.state is State.ENABLED
    assert "'Enable'" in result.reason and all(word in result.reason for word in COMMANDS)


def test_the_estop_disables_and_enable_waits_for_its_reset():
    arm = _arm(State.ENABLED)
    arm.command("home")
    arm.estop()
    assert arm.state is State.DISABLED and not arm.homing and arm.homed
    assert not arm.command("enable", estopped=True).ok
    assert arm.command("enable", estopped=False).ok


def test_a_fault_stays():
    arm = _arm(State.ENABLED)
    arm.fault()
    arm.estop()
    assert arm.state is State.FAULT and "control loop" in arm.motion_refusal()
