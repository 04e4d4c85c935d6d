#!/usr/bin/env bash
# The test job: set up, then lint (ruff), type-check (mypy, strict on the package) and run the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-venv.sh dev
.venv/bin/ruff check src tests bench
.venv/bin/ruff format --check src tests bench
.venv/bin/mypy
exec .venv/bin/python -m pytest "$@"
