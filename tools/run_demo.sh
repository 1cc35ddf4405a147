#!/usr/bin/env bash
# The main job (make demo): set up if needed, then the full pipeline on the paper's case:
# 8 trials planned, solved, executed on the mock Raven II and recorded, then Table I; then one
# trial of the straight example wound (4 stitches) with Table I per stitch.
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
# Then one whole wound (docs/wound.md): the straight example's 4 stitches, one trial, Table I per
# stitch and over all of them.
wound_out="${DEMO_WOUND_OUT:-trials/wound_straight}"
rm -rf "$wound_out"
suture_trials --wound config/wound_straight.yaml --trials 1 --out "$wound_out"
