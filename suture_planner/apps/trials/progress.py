"""A progress bar for the trial runner: one line per trial, redrawn in place on a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 30


class Progress:
    """Shows trial k of N, its current step and the fraction of the stitch done."""

    def __init__(self, stream: TextIO = sys.stderr) -> None:
        self.stream = stream
        self.interactive = stream.isatty()
        self.trial = 0
        self.trials = 1
        self.step_name = ""
        self.done_fraction = 0.0
        self._started = time.monotonic()
        self._last_draw = 0.0

    def start_trial(self, trial: int, trials: int) -> None:
        self.trial, self.trials = trial, trials
        self.done_fraction = 0.0
        self.step_name = ""  # not the last step of the trial before
        self._draw(force=True)

    def step(self, name: str) -> None:
        self.step_name = name
        self._draw(force=not self.interactive)

    def fraction(self, value: float) -> None:
        self.done_fraction = min(max(value, 0.0), 1.0)
        self._draw()

    def note(self, text: str) -> None:
        """A line that stays (e.g. a trial's message counts)."""
        if self.interactive:
            self.stream.write("\r\033[K")
        self.stream.write(f"  {text}\n")
        self.stream.flush()

    def done(self) -> None:
        if self.interactive:
            self.stream.write("\n")
        self.stream.write(f"trials finished in {time.monotonic() - self._started:.0f} s\n")
        self.stream.flush()

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and (not self.interactive or now - self._last_draw < 0.2):
            return
        self._last_draw = now
        overall = (self.trial + self.done_fraction) / self.trials
        filled = round(BAR_WIDTH * overall)
        line = (f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {100 * overall:5.1f} %  "
                f"trial {self.trial + 1}/{self.trials}: {self.step_name}")
        if self.interactive:
            self.stream.write(f"\r\033[K{line}")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
