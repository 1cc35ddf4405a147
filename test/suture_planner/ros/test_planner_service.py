"""Fuzz of the planner node's answer path: in-process (planner_service) and over DDS.

Every request is answered either success=false with a message naming a request field, or
success=true with a feasible, finite plan; the node never dies and its memory stays flat.
``plan_requests()`` draws a valid request (near the paper's stitch), then breaks none, a few
or all of its fields with anything the message type can carry: NaN, +-inf, huge, tiny and
negative numbers, out-of-range modes, empty, oversized and unknown needle names, odd frame ids.
Most requests are invalid and a smaller share (about one in eight) is valid: a refusal takes
well under a millisecond, a plan 5-20 ms, so ten thousand cases stay affordable while
the planner itself still runs on hundreds of them.
"""

from __future__ import annotations

import math
from functools import reduce
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from suture_msgs.srv import PlanSuture

from suture_planner.core.catalog import load_catalog
from suture_planner.ros import conversions
from suture_planner.ros.planner_service import (
    PARAMETER_DEFAULTS,
    answer_plan_request,
    settings_from_parameters,
)

IN_PROCESS_CASES = 10_000
IN_PROCESS_RUNS = 4  # independent runs of a quarter each, which two test workers share
DDS_CASES = 500
MAX_RSS_GROWTH_MB = 20.0

CATALOG_NAMES = tuple(needle.name for needle in load_catalog(None))
WEIGHT_FIELDS = tuple(f"weights.{name}"
                      for name in PlanSuture.Request().weights.get_fields_and_field_types())
POSITION_FIELDS = tuple(f"tissue.wound_frame.pose.position.{a}" for a in "xyz")
ORIENTATION_FIELDS = tuple(f"tissue.wound_frame.pose.orientation.{a}" for a in "xyzw")
NUMBER_FIELDS = ("tissue.tissue_angle", "tissue.entry_exit_distance", "tissue.wound_width",
                 "tissue.desired_depth", "constraints.min_grasp_length",
                 "constraints.tissue_clearance", *WEIGHT_FIELDS, *POSITION_FIELDS,
                 *ORIENTATION_FIELDS)
#: Fields with values the planner must refuse (most wild values are refused).
REFUSABLE_FIELDS = (*NUMBER_FIELDS[:6], "mode")
ALL_FIELDS = (*NUMBER_FIELDS, "tissue.wound_frame.header.frame_id",
              "tissue.wound_frame.header.stamp", "mode", "needle_names", "use_node_defaults")
#: What a refusal may name: a request field, a group of them ("weights: ... all are 0"), or
#: the node parameter standing in for one (use_node_defaults).
NAMEABLE = (*ALL_FIELDS, "tissue.wound_frame.pose.position",
            "tissue.wound_frame.pose.orientation", "weights:", "default_constraints.")

_special_floats = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308,
                                   5e-324, -5e-324, -1.0, -1e-12, 1e12, 1e200, -1e200])
wild_floats = st.one_of(_special_floats, _special_floats,
                        st.floats(allow_nan=True, allow_infinity=True))
needle_names = st.one_of(
    st.sampled_from(CATALOG_NAMES),
    st.sampled_from(CATALOG_NAMES).map(lambda name: f"  {name.upper()} "),
    st.text(max_size=20),
    st.integers(2000, 3000).map(lambda n: "x" * n),  # an oversized name
)
wild_values = {
    **dict.fromkeys(NUMBER_FIELDS, wild_floats),
    "tissue.wound_frame.header.frame_id": st.one_of(
        st.just(""), st.text(max_size=30), st.integers(5000, 6000).map(lambda n: "a/" * n)),
    "tissue.wound_frame.header.stamp": st.tuples(st.integers(-2**31, 2**31 - 1),
                                                 st.integers(0, 2**32 - 1)),
    "mode": st.integers(0, 255),
    "needle_names": st.one_of(
        st.just([]),
        st.lists(needle_names, max_size=5),
        st.integers(1000, 20000).map(lambda n: [CATALOG_NAMES[0]] * n),  # oversized
        st.integers(1000, 5000).map(lambda n: [f"unknown_{k}" for k in range(n)]),
    ),
    "use_node_defaults": st.booleans(),
}
#: Values the planner must refuse in REFUSABLE_FIELDS: non-finite or negative, bad modes.
refused_values = {
    **dict.fromkeys(REFUSABLE_FIELDS[:6], st.one_of(
        st.sampled_from([math.nan, math.inf, -math.inf, -1e308]),
        st.floats(max_value=-1e-300, allow_infinity=False))),
    "mode": st.integers(2, 255),
}
# Four geometries the planner's cache keeps warm, and others around the paper's stitch.
_cached_tissues = st.sampled_from([(4 * math.pi / 5, 0.016, 0.0055), (math.pi, 0.016, 0.0055),
                     (2 * math.pi / 3, 0.018, 0.006), (4 * math.pi / 5, 0.014, 0.004)])
valid_tissues = st.one_of(
    _cached_tissues, _cached_tissues, _cached_tissues,
    st.tuples(st.floats(2.0, math.pi), st.floats(0.012, 0.020), st.floats(0.003, 0.007)),
)
valid_weights = st.lists(st.floats(0.1, 10.0), min_size=6, max_size=6)
valid_names = st.one_of(st.just([]), st.lists(st.sampled_from(CATALOG_NAMES), min_size=1,
                                              max_size=4))


#: The share of each kind of request, out of 32 (hypothesis draws the integers about evenly).
VALID_KINDS, ANY_BROKEN_KINDS, ALL_BROKEN_KIND = range(10, 13), (13, 14), 17

# Built once: building a strategy inside a draw costs more than drawing from it.
_kinds = st.integers(0, 31)
_some_fields = [st.lists(st.sampled_from(ALL_FIELDS), min_size=n, max_size=2, unique=True)
                for n in (0, 1)]
_refusable_fields = st.sampled_from(REFUSABLE_FIELDS)
_booleans = st.booleans()
_valid_modes = st.sampled_from([PlanSuture.Request.MODE_CATALOG] * 3
                               + [PlanSuture.Request.MODE_CONTINUOUS])


def _set(request: PlanSuture.Request, path: str, value) -> None:
    *parents, name = path.split(".")
    owner = reduce(getattr, parents, request)
    if path.endswith("stamp"):
        owner.stamp.sec, owner.stamp.nanosec = value
    else:
        setattr(owner, name, value)


@st.composite
def valid_requests(draw: st.DrawFn) -> PlanSuture.Request:
    """The paper's kind of stitch, in a wound frame at the origin of ``raven_base``."""
    request = PlanSuture.Request()
    tissue = request.tissue
    tissue.tissue_angle, tissue.entry_exit_distance, tissue.wound_width = draw(valid_tissues)
    tissue.wound_frame.header.frame_id = "raven_base"
    tissue.wound_frame.pose.orientation.w = 1.0
    for field, weight in zip(WEIGHT_FIELDS, draw(valid_weights), strict=True):
        _set(request, field, weight)
    request.use_node_defaults = draw(_booleans)
    request.mode = draw(_valid_modes)
    request.needle_names = draw(valid_names)
    return request


@st.composite
def plan_requests(draw: st.DrawFn) -> PlanSuture.Request:
    """A request with none (3 in 32), one to three (28 in 32) or all of its fields broken.

    Of the requests with some fields broken, 26 in 32 break a field the planner must refuse
    (tissue, constraints, mode), which keeps the share of (slow) valid plans near one in eight.
    """
    request = draw(valid_requests())
    kind = draw(_kinds)
    if kind in VALID_KINDS:
        return request
    if kind == ALL_BROKEN_KIND:
        broken = ALL_FIELDS
    else:
        broken = draw(_some_fields[kind in ANY_BROKEN_KINDS])
        if kind not in ANY_BROKEN_KINDS:
            refused = draw(_refusable_fields)
            _set(request, refused, draw(refused_values[refused]))
            request.use_node_defaults &= not refused.startswith("constraints.")
    for field in broken:
        _set(request, field, draw(wild_values[field]))
    return request


def check_answer(request: PlanSuture.Request, response: PlanSuture.Response) -> None:
    """success=false naming a request field, or success=true with a feasible, finite plan."""
    if not response.success:
        assert any(field in response.message for field in NAMEABLE), response.message
        assert len(response.message) < 2000, response.message[:300]
        return
    assert response.needle.name, response.message
    assert math.isfinite(response.cost), response.message
    predicted = [getattr(response.predicted, name)
                 for name in response.predicted.get_fields_and_field_types()]
    assert np.all(np.isfinite(predicted)), predicted
    minimum_grasp = (0.010 if request.use_node_defaults
                     else request.constraints.min_grasp_length)
    assert response.predicted.grasp_length >= minimum_grasp - 1e-9, response.message
    if request.needle_names and request.mode == PlanSuture.Request.MODE_CATALOG:
        wanted = {name.strip().casefold() for name in request.needle_names}
        assert response.needle.name.casefold() in wanted, response.needle.name
    trajectory = conversions.trajectory_from_msg(response.trajectory)
    # An empty wound frame means the node's default frame: nothing goes out with frame ''.
    expected_frame = request.tissue.wound_frame.header.frame_id or NODE_SETTINGS.default_frame
    assert trajectory.frame_id == expected_frame
    assert np.all(np.isfinite(trajectory.needle_poses))


NODE_SETTINGS = settings_from_parameters(PARAMETER_DEFAULTS)


@pytest.mark.parametrize("run", range(IN_PROCESS_RUNS))
def test_every_request_is_answered_in_process(run):
    """IN_PROCESS_CASES requests over IN_PROCESS_RUNS independent runs; each run answers all
    of its requests, plans many stitches and refuses many requests."""
    cases = IN_PROCESS_CASES // IN_PROCESS_RUNS
    answered = {"valid": 0, "refused": 0}

    @settings(max_examples=cases, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(plan_requests())
    def answer(request):
        response, outcome = answer_plan_request(request, NODE_SETTINGS, Time())
        check_answer(request, response)
        assert (outcome is not None) == response.success
        answered["valid" if response.success else "refused"] += 1

    answer()
    assert sum(answered.values()) >= cases, answered
    assert answered["valid"] >= cases // 20, answered
    assert answered["refused"] >= cases // 2, answered


def rss_mb(pid: int) -> float:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(next(line.split()[1] for line in status.splitlines()
                    if line.startswith("VmRSS:"))) / 1024


@pytest.fixture
def planner_node(start_process, ros):
    node = start_process("planner_node")
    client = ros.node.create_client(PlanSuture, "/plan_suture")
    assert client.wait_for_service(timeout_sec=30.0), node.output()
    return node, client


def test_every_request_over_dds_is_answered_and_the_node_stays_small(planner_node, ros):
    node, client = planner_node
    warmup = draw_examples(20)
    for request in warmup:  # imports, caches and DDS buffers settle before the first RSS
        assert ros.call(client, request, timeout=60.0) is not None, node.output()
    rss_before = rss_mb(node.process.pid)
    counts = {"valid": 0, "refused": 0}

    @settings(max_examples=DDS_CASES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow,
                                     HealthCheck.function_scoped_fixture])
    @given(plan_requests())
    def call(request):
        response = ros.call(client, request, timeout=60.0)
        assert response is not None, f"no answer; planner_node log:\n{node.output()[-3000:]}"
        check_answer(request, response)
        counts["valid" if response.success else "refused"] += 1

    call()
    assert node.process.poll() is None, node.output()[-3000:]
    growth = rss_mb(node.process.pid) - rss_before
    assert sum(counts.values()) >= DDS_CASES and counts["valid"] >= DDS_CASES // 20, counts
    assert growth <= MAX_RSS_GROWTH_MB, f"planner_node RSS grew {growth:.1f} MB"


def draw_examples(count: int) -> list[PlanSuture.Request]:
    """``count`` requests of the same mix, drawn outside a hypothesis test."""
    drawn: list[PlanSuture.Request] = []

    @settings(max_examples=count, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(plan_requests())
    def collect(request):
        drawn.append(request)

    collect()
    return drawn
