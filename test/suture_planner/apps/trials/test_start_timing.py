"""The start lead of goals that begin together adapts to the measured acceptance times."""

from __future__ import annotations

import pytest

from suture_planner.apps.trials.start_timing import MAX_LEAD_S, MIN_LEAD_S, StartLead


def test_an_idle_machine_gets_the_floor():
    lead = StartLead()
    assert lead.lead_s == MIN_LEAD_S
    lead.observe(0.01)
    assert lead.lead_s == MIN_LEAD_S
    assert lead.start_ns(10**18) == 10**18 + int(MIN_LEAD_S * 1e9)


def test_slow_acceptance_lengthens_the_lead_up_to_the_cap_and_it_recovers():
    lead = StartLead()
    lead.observe(0.4)  # the delay that made make demo fail (0.39 s) comes back as a lead
    assert lead.lead_s == pytest.approx(1.6)
    lead.observe(30.0)
    assert lead.lead_s == MAX_LEAD_S
    for _ in range(8):  # only the recent ones count
        lead.observe(0.05)
    assert lead.lead_s == MIN_LEAD_S
