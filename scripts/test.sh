#!/usr/bin/env bash
# Set up a virtual environment, build nurbsray with its test and io extras, run the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
. .venv/bin/activate
pip install -q --upgrade pip
pip install -q -e ".[test,io]"
python -m pytest -q "$@"
