"""CRTK's operating state of one arm and its state commands (no ROS).

A CRTK arm (docs/crtk.md) is in one of four states, and separately homed or not, busy or not:

* ``DISABLED``: no motion; ``enable`` goes to ENABLED (refused while the e-stop holds);
* ``ENABLED``: motion is accepted once the arm is homed; ``home`` moves it to its home pose
  (busy while it moves, then homed); ``pause`` goes to PAUSED;
* ``PAUSED``: the arm holds, motion is refused; ``resume`` goes back to ENABLED;
* ``FAULT``: the control loop failed; nothing is accepted any more.

``disable`` goes to DISABLED from ENABLED or PAUSED and stops any motion; ``unhome`` forgets the
home (motion refused until homed again). The e-stop forces DISABLED. :class:`ArmState` holds
this and answers every command with a :class:`StateCommandResult` saying what the driver must
do; an unknown word or a command the state does not allow changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class State(str, Enum):
    """Values of crtk_msgs/OperatingState.state."""

    DISABLED = "DISABLED"
    ENABLED = "ENABLED"
    PAUSED = "PAUSED"
    FAULT = "FAULT"


COMMANDS = ("enable", "disable", "home", "unhome", "pause", "resume")
"""The words a CRTK arm's state_command accepts."""


class Action(str, Enum):
    """What the driver does after an accepted state command."""

    NONE = "none"
    STOP = "stop"
    """Stop any motion and hold where the arm is."""
    HOME = "home"
    """Start the move to the home pose; :meth:`ArmState.homing_ended` when it ends."""


@dataclass(frozen=True)
class StateCommandResult:
    """The project's result convention: ``ok``, ``reason`` (why not), and the driver's action."""

    ok: bool
    reason: str = ""
    action: Action = Action.NONE


class ArmState:
    """The operating state of one arm; not thread-safe (the driver holds its lock)."""

    def __init__(self, ready: bool = False) -> None:
        """``ready``: start ENABLED and homed (else DISABLED and not homed, as CRTK arms do)."""
        self.state = State.ENABLED if ready else State.DISABLED
        self.homed = ready
        self.homing = False
        """True while the home move runs."""

    def motion_refusal(self) -> str:
        """Why motion is refused now ('' when it is allowed)."""
        if self.state is not State.ENABLED:
            return f"the arm is {self.state.value}" + {
                State.DISABLED: "; send enable",
                State.PAUSED: "; send resume",
                State.FAULT: ": the control loop failed",
            }[self.state]
        if self.homing:
            return "the arm is homing"
        if not self.homed:
            return "the arm is not homed; send home"
        return ""

    def command(self, word: str, estopped: bool = False) -> StateCommandResult:
        """Apply one state command; ``estopped``: the e-stop holds (enable refused)."""
        if word not in COMMANDS:
            return StateCommandResult(False, f"unknown state command {word!r}; accepted: "
                                             f"{', '.join(COMMANDS)}")
        if self.state is State.FAULT:
            return StateCommandResult(False, f"{word} refused: the arm is in FAULT (the control "
                                             "loop failed); restart the driver")
        return getattr(self, f"_{word}")(estopped)

    def _enable(self, estopped: bool) -> StateCommandResult:
        if estopped:
            return StateCommandResult(False, "enable refused: the e-stop is engaged; call "
                                             "estop_reset first")
        if self.state is State.PAUSED:
            return StateCommandResult(False, "enable refused: the arm is PAUSED; send resume")
        self.state = State.ENABLED
        return StateCommandResult(True)

    def _disable(self, _estopped: bool) -> StateCommandResult:
        self.state = State.DISABLED
        self.homing = False
        return StateCommandResult(True, action=Action.STOP)

    def _home(self, _estopped: bool) -> StateCommandResult:
        if self.state is not State.ENABLED:
            return StateCommandResult(False, f"home refused: the arm is {self.state.value}; "
                                             "home needs ENABLED")
        self.homing = True
        return StateCommandResult(True, action=Action.HOME)

    def _unhome(self, _estopped: bool) -> StateCommandResult:
        self.homed = False
        was_homing, self.homing = self.homing, False
        return StateCommandResult(True, action=Action.STOP if was_homing else Action.NONE)

    def _pause(self, _estopped: bool) -> StateCommandResult:
        if self.state is not State.ENABLED:
            return StateCommandResult(False, f"pause refused: the arm is {self.state.value}; "
                                             "pause needs ENABLED")
        self.state = State.PAUSED
        self.homing = False
        return StateCommandResult(True, action=Action.STOP)

    def _resume(self, _estopped: bool) -> StateCommandResult:
        if self.state is not State.PAUSED:
            return StateCommandResult(False, f"resume refused: the arm is {self.state.value}; "
                                             "resume needs PAUSED")
        self.state = State.ENABLED
        return StateCommandResult(True)

    def homing_ended(self, success: bool) -> None:
        """The home move ended: homed when it arrived."""
        if self.homing:
            self.homing = False
            self.homed = self.homed or success

    def estop(self) -> None:
        """The e-stop forces DISABLED (a failed loop stays FAULT)."""
        if self.state is not State.FAULT:
            self.state = State.DISABLED
        self.homing = False

    def fault(self) -> None:
        self.state = State.FAULT
        self.homing = False
