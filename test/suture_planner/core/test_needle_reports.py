"""Why a needle is unusable: the greedy cover of its segments, for many groups at once."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from suture_planner.core.model import CONSTRAINT_NAMES, MIRRORED_CONSTRAINT
from suture_planner.core.needle_reports import ruling_constraints


def cover_one_group(violated, nonempty):
    """Reference: the greedy cover of one group, one constraint at a time."""
    reach = [CONSTRAINT_NAMES.index(n) for n in ("entry_reach", "exit_reach")]
    spanning = nonempty & ~violated[reach[0]] & ~violated[reach[1]]
    if not spanning.any():
        return ("entry_reach", "exit_reach")
    rows = [i for i in range(len(CONSTRAINT_NAMES)) if i not in reach]
    uncovered, chosen = spanning.copy(), []
    while uncovered.any():
        counts = [int(np.count_nonzero(violated[i] & uncovered)) for i in rows]
        best = int(np.argmax(counts))
        if counts[best] == 0:
            break
        chosen.append(CONSTRAINT_NAMES[rows[best]])
        uncovered &= ~violated[rows[best]]
    named = set(chosen) | {MIRRORED_CONSTRAINT[n] for n in chosen}
    return tuple(n for n in CONSTRAINT_NAMES if n in named)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1))
def test_groups_at_once_match_one_group_at_a_time(seed):
    rng = np.random.default_rng(seed)
    groups, segments = int(rng.integers(1, 6)), int(rng.integers(1, 40))
    violated = rng.random((groups, len(CONSTRAINT_NAMES), segments)) < rng.random()
    nonempty = rng.random((groups, segments)) < 0.7
    assert ruling_constraints(violated, nonempty) == [
        cover_one_group(violated[g], nonempty[g]) for g in range(groups)]


def test_a_constraint_failing_everywhere_alone_rules_a_needle_out():
    violated = np.zeros((1, len(CONSTRAINT_NAMES), 10), dtype=bool)
    violated[0, CONSTRAINT_NAMES.index("grasp_switching")] = True
    violated[0, CONSTRAINT_NAMES.index("bite_clearance"), :4] = True
    assert ruling_constraints(violated, np.ones((1, 10), dtype=bool)) == [("grasp_switching",)]
