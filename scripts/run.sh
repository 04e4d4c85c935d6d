#!/usr/bin/env bash
# The main job: set up, plan the example stroke and reproduce the paper's figures into ./figures.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh plots
mkdir -p figures
.venv/bin/fingerdrive plan examples/stroke_s_bend.json --out figures/plan_s_bend.json
exec .venv/bin/fingerdrive figures --out figures "$@"
