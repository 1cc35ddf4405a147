"""The start stamp of goals that must begin together: far enough ahead to survive the load.

Both arms' stitch goals carry one ``header.stamp``; the driver refuses a stamp already past
when the goal reaches it. The stamp is taken only once both action servers are ready, and its
lead over the clock adapts to how long goals have taken to be accepted lately: a loaded machine
gets a longer lead, an idle one the floor. Goals that need not start together (the move from
home) carry a zero stamp and start on acceptance.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

MIN_LEAD_S = 0.5  # the lead on an idle machine
MAX_LEAD_S = 5.0  # the driver accepts stamps up to 10 s ahead
LEAD_FACTOR = 4.0  # times the slowest recent acceptance


@dataclass
class StartLead:
    """Recent goal acceptance times (s) and the lead they call for."""

    recent: deque[float] = field(default_factory=lambda: deque(maxlen=8))

    def observe(self, acceptance_s: float) -> None:
        """Record how long one goal took from sending to its acceptance."""
        self.recent.append(max(0.0, acceptance_s))

    @property
    def lead_s(self) -> float:
        slowest = max(self.recent, default=0.0)
        return min(MAX_LEAD_S, max(MIN_LEAD_S, LEAD_FACTOR * slowest))

    def start_ns(self, now_ns: int) -> int:
        return now_ns + int(self.lead_s * 1e9)
