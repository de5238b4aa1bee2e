#!/usr/bin/env bash
# Set up if needed, then run one headless PyBullet sorting episode and print its report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
mkdir -p out
exec .venv/bin/executive run --driver pybullet --objects 5 --seed 1 --method push-pick --json out/demo.json "$@"
