#!/usr/bin/env bash
# The test command (make test): set up from scratch if needed, lint, run every test.
# Exits non-zero on any failure, and when no test ran at all.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
started=$SECONDS
bash tools/setup_env.sh
# shellcheck disable=SC1091
. ./env.sh
echo "[test] ruff"
ruff check .
# Two workers (pytest-xdist), each on a ROS_DOMAIN_ID of its own; tests that share a module's
# nodes stay on one worker (test/conftest.py). The 20 slowest tests are listed at the end, so
# that the next slow one is seen when it arrives.
echo "[test] pytest on 2 workers (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a ROS_DOMAIN_ID per worker)"
status=0
python -m pytest -n 2 --dist loadgroup --durations=20 "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "[test] pytest collected no tests: that is a failure" >&2
fi
echo "[test] wall time from the start of 'make test': $((SECONDS - started)) s"
exit "$status"
