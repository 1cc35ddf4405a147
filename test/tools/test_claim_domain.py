"""tools/claim_domain.sh (make demo's domain): a locked domain is passed over, and the lock is
held while the demo runs, by the same flock locks that test/conftest.py takes."""

from __future__ import annotations

import fcntl
import subprocess
import tempfile
from contextlib import ExitStack
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LOCK_DIR = Path(tempfile.gettempdir()) / "suture_planner_test_domains"


def claim(command: str = 'echo "$ROS_DOMAIN_ID"') -> subprocess.CompletedProcess:
    script = f". tools/claim_domain.sh && {command}"
    return subprocess.run(["bash", "-c", script], cwd=ROOT, capture_output=True, text=True,
                          env={"PATH": "/usr/bin:/bin"}, timeout=30)


def hold(stack: ExitStack, ids) -> dict:
    """Lock the domain ids that nobody else holds; returns ours, id -> open lock file."""
    LOCK_DIR.mkdir(exist_ok=True)
    held = {}
    for domain_id in ids:
        handle = stack.enter_context(open(LOCK_DIR / f"{domain_id}.lock", "w"))  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            continue
        held[domain_id] = handle
    return held


def test_the_claim_takes_the_one_free_domain_and_holds_it_while_running():
    with ExitStack() as stack:
        held = hold(stack, range(101, 201))
        if not held:
            pytest.skip("every demo domain is in use on this machine right now")
        free, handle = held.popitem()
        handle.close()  # the only one of 101-200 that nobody holds
        result = claim(f'echo "$ROS_DOMAIN_ID"; flock -n "{LOCK_DIR}/$ROS_DOMAIN_ID.lock" true '
                       '&& echo free || echo held')
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [str(free), "held"]


def test_all_domains_locked_is_a_clear_error():
    with ExitStack() as stack:
        held = hold(stack, range(101, 201))
        if len(held) < 100:
            pytest.skip("some demo domains are in use on this machine right now")
        result = claim()
    assert result.returncode == 1
    assert "no free ROS_DOMAIN_ID in 101-200" in result.stderr


def test_a_chosen_domain_is_kept():
    result = subprocess.run(["bash", "-c", '. tools/claim_domain.sh && echo "$ROS_DOMAIN_ID"'],
                            cwd=ROOT, capture_output=True, text=True, timeout=30,
                            env={"PATH": "/usr/bin:/bin", "ROS_DOMAIN_ID": "7"})
    assert result.stdout.strip() == "7"
