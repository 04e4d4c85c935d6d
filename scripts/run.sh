#!/usr/bin/env bash
# The main job: set up, plan the example stroke, simulate Figure 10's scenario, draw the figures.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh plots
mkdir -p figures
.venv/bin/fingerdrive plan examples/stroke_s_bend.json --out figures/plan_s_bend.json
.venv/bin/fingerdrive simulate fig10_dynamic --out figures/run_fig10.json
exec .venv/bin/fingerdrive figures --out figures "$@"
