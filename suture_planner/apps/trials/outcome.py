"""How each trial of a run ended, and the run's report: completed, retried, failed, and why.

A trial that fails for a transient reason (no answer in time, a start stamp gone stale, a
dropped reply) is run once more; any other failure (a plan refused, a driver that died) is
final. The report lists every trial with its attempts and reasons, is written beside the bags
(``run_report.md``) and ends with the line that the run's exit status agrees with.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from suture_planner.core.errors import SuturePlannerError

EXIT_COMPLETED, EXIT_SOME_FAILED, EXIT_NONE_COMPLETED = 0, 1, 3


class TrialFailedError(SuturePlannerError):
    """A step of a trial did not succeed (the message says which and why)."""

    transient = False


class TransientTrialError(TrialFailedError):
    """A failure that a second attempt can overcome: a timeout, a stale stamp, a lost reply."""

    transient = True


class Status(str, Enum):
    COMPLETED = "completed"
    FAILED = "failed"
    INTERRUPTED = "interrupted"


@dataclass
class TrialOutcome:
    """One trial: its status and the reason each failed attempt gave (in order)."""

    trial: int
    bag: Path
    status: Status = Status.COMPLETED
    reasons: list[str] = field(default_factory=list)

    @property
    def retried(self) -> bool:
        return len(self.reasons) >= (1 if self.status is Status.COMPLETED else 2)

    def describe(self) -> str:
        text = f"trial {self.trial:02d}: {self.status.value}"
        if self.retried:
            text += f" after a retry ({self.reasons[0]})"
        if self.status is not Status.COMPLETED and self.reasons:
            text += f": {self.reasons[-1]}"
        return text


@dataclass
class RunReport:
    """The outcomes of a run's trials, in order."""

    outcomes: list[TrialOutcome] = field(default_factory=list)

    @property
    def completed_bags(self) -> list[Path]:
        return [o.bag for o in self.outcomes if o.status is Status.COMPLETED]

    def count(self, status: Status) -> int:
        return sum(outcome.status is status for outcome in self.outcomes)

    @property
    def retried(self) -> int:
        return sum(outcome.retried for outcome in self.outcomes)

    @property
    def exit_status(self) -> int:
        if not self.count(Status.COMPLETED):
            return EXIT_NONE_COMPLETED
        return EXIT_COMPLETED if self.count(Status.COMPLETED) == len(self.outcomes) else (
            EXIT_SOME_FAILED)

    def summary_line(self) -> str:
        """The run's last line: how many trials completed, were retried and failed."""
        line = (f"suture_trials: {self.count(Status.COMPLETED)} of {len(self.outcomes)} trials "
                f"completed, {self.retried} retried, {self.count(Status.FAILED)} failed")
        if self.count(Status.INTERRUPTED):
            line += f", {self.count(Status.INTERRUPTED)} interrupted"
        return line

    def write(self, directory: Path) -> Path:
        path = Path(directory) / "run_report.md"
        lines = ["# Trial run", "", *(f"- {o.describe()}" for o in self.outcomes), "",
                 self.summary_line(), ""]
        path.write_text("\n".join(lines))
        return path
