#!/usr/bin/env bash
# The whole test suite: set up ./.venv, then run pytest on two workers.
set -euo pipefail
source "$(dirname "$0")/_setup_venv.sh"
python -m pytest -q -n 2 tests "$@"
