#!/usr/bin/env bash
# The main job (make demo): set up if needed, then the full pipeline on the paper's case:
# 8 trials planned, solved, executed on the mock Raven II and recorded, then Table I.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash tools/setup_env.sh
# shellcheck disable=SC1091
. ./env.sh
# A domain of its own, under a lock, unless the caller chose one (suture_trials itself refuses
# a domain that already runs our nodes).
# shellcheck disable=SC1091
. tools/claim_domain.sh
echo "[demo] ROS_DOMAIN_ID=$ROS_DOMAIN_ID"
out="${DEMO_OUT:-trials/paper_case}"
rm -rf "$out"
suture_trials --trials 8 --out "$out" "$@"
