#!/usr/bin/env bash
# The main job with its defaults: set up ./.venv, then run the free-flexion demo (Fig. 9b) into ./out.
set -euo pipefail
source "$(dirname "$0")/_setup_venv.sh"
python -m experiments.free_flexion "$@"
