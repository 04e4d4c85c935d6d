#!/usr/bin/env bash
# The main job: set up, then serve the touch interface on the built-in simulated world (three Pioneer
# 2-DXE robots, static and moving obstacles). Open the printed operator link. Extra args go to serve,
# e.g. --scenario warehouse_map, --robots 5, --port 9000.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh server,plots,ros2,record
exec .venv/bin/fingerdrive serve "$@"
