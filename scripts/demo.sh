#!/usr/bin/env bash
# Set up if needed, then run one headless PyBullet sorting episode, print its report, and write its
# tick log and the replay viewer (open out/demo-view.html in any browser).
set -euo pipefail
cd "$(dirname "$0")/.."
EXECUTIVE_NO_BROWSER=1 bash scripts/bootstrap.sh  # the demo needs no browser
mkdir -p out
.venv/bin/executive run --driver pybullet --objects 5 --seed 1 --method push-pick --json out/demo.json \
    --trace out/demo-trace.jsonl "$@"
.venv/bin/executive view out/demo-trace.jsonl --out out/demo-view.html
