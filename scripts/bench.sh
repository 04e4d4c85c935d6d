#!/usr/bin/env bash
# The benchmarks: set up with the peers (bench extra) and write bench/RESULTS.md. Args: sections.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh dev,bench
cd bench
exec ../.venv/bin/python run.py "$@"
